"""River-style detectors, the registry, and their parity with the kernel's detector."""

from __future__ import annotations

import numpy as np
import pytest

from dynrl_cli.agents import registry
from dynrl_cli.agents.detector import MacdDetector
from dynrl_cli.agents.streaming import (
    Adwin,
    EntropyMacd,
    EntropyWatch,
    PageHinkley,
    boltzmann,
    normalised_entropy,
)


def _hits(det: object, xs: list[float]) -> list[int]:
    return [i for i, x in enumerate(xs) if det.update(x).drift_detected]  # type: ignore[attr-defined]


def test_entropy_macd_has_the_papers_defaults_and_river_style() -> None:
    d = EntropyMacd()
    assert (d.theta_t, d.theta_m, d.ema_short, d.ema_long, d.signal, d.signal_kind) == (
        5, 0.01, 12, 26, 9, "sma")
    assert d.update(0.5) is d and d.drift_detected is False
    assert _hits(EntropyMacd(), [0.9] * 500) == []  # a flat stream never crosses


# ema_short=1 (k=1: the short EMA is the value), ema_long=3 (k=1/2), signal of 2 values:
#   x=1: short 1, long 1,    macd  0
#   x=0: short 0, long 1/2,  macd -1/2,  signal (0 - 1/2)/2 = -1/4: macd below it
#   x=0: short 0, long 1/4,  macd -1/4,  signal (-1/2 - 1/4)/2 = -3/8: crossed upwards,
#        negative, rose by 1/4 > theta_m: a detection at the third value
#   x=1: short 1, long 5/8,  macd  3/8,  signal (-1/4 + 3/8)/2 = 1/16
SMALL = {"ema_short": 1, "ema_long": 3, "signal": 2, "theta_t": 1}


def test_entropy_macd_by_hand() -> None:
    d = EntropyMacd(theta_m=0.0, **SMALL)
    seen = []
    for x in [1.0, 0.0, 0.0, 1.0]:
        d.update(x)
        seen.append((d.macd, d.signal_value, d.drift_detected))
    assert seen == [(0.0, 0.0, False), (-0.5, -0.25, False), (-0.25, -0.375, True),
                    (0.375, 0.0625, False)]
    # the rise was 1/4: theta_m = 0.3 asks for more
    assert _hits(EntropyMacd(theta_m=0.3, **SMALL), [1.0, 0.0, 0.0, 1.0]) == []
    # theta_t = 2: only every second sample feeds the EMAs (the latest, or the pair's mean)
    kw = {**SMALL, "theta_t": 2}
    assert _hits(EntropyMacd(theta_m=0.0, **kw), [9, 1, 9, 0, 9, 0, 9, 1]) == [5]
    assert _hits(EntropyMacd(theta_m=0.0, feed="mean", **kw), [2, 0, 0, 0, 0, 0]) == [5]
    # an EMA signal line (k = 2/3): -1/3 after the second value, then
    # (1/3)(-1/3) + (2/3)(-1/4) = -5/18 < -1/4: the cross is at the third value again
    d = EntropyMacd(theta_m=0.0, signal_kind="ema", **SMALL)
    assert _hits(d, [1.0, 0.0, 0.0]) == [2] and d.signal_value == pytest.approx(-5 / 18)
    with pytest.raises(ValueError, match="ema_short"):
        EntropyMacd(ema_short=26, ema_long=12)


def test_page_hinkley_by_hand() -> None:
    # delta 0, alpha 1: x=0, 0: mean 0, sums 0; x=2: mean 2/3, deviation 4/3, the rise of
    # the cumulative sum over its minimum 4/3 > 1: a detection at the third value
    ph = PageHinkley(min_instances=1, delta=0.0, threshold=1.0, alpha=1.0, mode="up")
    assert _hits(ph, [0.0, 0.0, 2.0]) == [2]
    assert _hits(PageHinkley(min_instances=1, delta=0.0, threshold=1.5, alpha=1.0, mode="up"),
                 [0.0, 0.0, 2.0]) == []
    assert _hits(PageHinkley(min_instances=4, delta=0.0, threshold=1.0, alpha=1.0, mode="up"),
                 [0.0, 0.0, 2.0]) == []  # too few values yet
    d = PageHinkley()
    assert (d.min_instances, d.delta, d.threshold, d.mode) == (30, 0.005, 50.0, "both")


def test_page_hinkley_and_adwin_against_river() -> None:
    drift = pytest.importorskip("river.drift")
    rng = np.random.default_rng(1)
    xs = np.concatenate([rng.normal(0.2, 0.05, 600), rng.normal(0.7, 0.05, 600),
                         rng.normal(0.3, 0.05, 600)]).tolist()

    def river_hits(det: object) -> list[int]:
        out = []
        for i, x in enumerate(xs):
            det.update(x)  # type: ignore[attr-defined]
            if det.drift_detected:  # type: ignore[attr-defined]
                out.append(i)
        return out

    assert _hits(PageHinkley(), xs) == river_hits(drift.PageHinkley()) != []
    both = river_hits(drift.ADWIN())
    assert _hits(Adwin(), xs) == both and len(both) >= 2
    up = _hits(Adwin(direction="up"), xs)
    # where ours differs: "up" keeps the cuts to a higher mean (the rise at 600), not the fall
    assert up and set(up) < set(both) and all(600 <= i < 1200 for i in up)


@pytest.mark.parametrize("kw", [{}, {"theta_t": 1}, {"signal_kind": "ema", "theta_t": 2},
                                {"feed": "mean", "theta_m": 0.0}, {"reset_history": True, "theta_t": 1},
                                {"ema_short": 3, "ema_long": 7, "signal": 4, "theta_t": 1}])
def test_parity_with_the_kernels_detector(kw: dict) -> None:
    # the same stream into the kernel's compiled macd_update (MacdDetector) and into the
    # Python EntropyMacd: the same detections, the same MACD and signal values
    total = 0
    for seed in range(4):
        rng = np.random.default_rng(seed)
        levels = [0.9, 0.5, 0.2, 0.6, 0.15, 0.8]  # learning lowers it, a change raises it
        xs = np.clip(np.concatenate([rng.normal(m, 0.08, 400) for m in levels]), 0, 1)
        kernel = MacdDetector(n_states=1, **kw)
        ours = EntropyMacd(**kw)
        for x in xs:
            k = kernel.update(0, float(x))
            ours.update(float(x))
            assert ours.drift_detected == k
            assert ours.macd == pytest.approx(kernel.macd(0), abs=1e-12)
            assert ours.n_macd == kernel.n_macd(0)
            total += k
    assert total >= 4  # the streams do make detections


def test_entropy_helpers() -> None:
    assert normalised_entropy(np.full(8, 1 / 8)) == pytest.approx(1.0)
    assert normalised_entropy(np.eye(8)[3]) == 0.0
    p = boltzmann(np.array([0.0, np.log(3.0)]), 1.0)
    np.testing.assert_allclose(p, [0.25, 0.75])
    np.testing.assert_allclose(boltzmann(np.array([[0.0, 0.1]]), 0.1)[0],
                               [1 / (1 + np.e), np.e / (1 + np.e)])


class _Above:
    """A user's detector: fires when the sample exceeds a level."""

    def __init__(self, level: float = 0.5) -> None:
        self.level, self.drift_detected = level, False

    def update(self, x: float) -> _Above:
        self.drift_detected = x > self.level
        return self


def test_a_users_detector_and_reaction_through_the_registry() -> None:
    registry.register_detector("above_test", _Above, replace=True)
    got = []
    registry.register_reaction("note_test", lambda tag: (lambda ev: got.append((tag, ev.cell, ev.step))),
                               replace=True)
    w = EntropyWatch("above_test", per="cell", reaction="note_test",
                     detector_kwargs={"level": 0.7}, reaction_kwargs={"tag": "x"})
    for step, (h, cell) in enumerate([(0.2, 1), (0.9, 1), (0.1, 2), (0.8, 2)]):
        w.feed(h, cell, step, 0)
    assert got == [("x", 1, 1), ("x", 2, 3)] and [d.cell for d in w.detections] == [1, 2]
    assert "above_test" in registry.detectors() and "macd" in registry.detectors()
    with pytest.raises(ValueError, match="already registered"):
        registry.register_detector("above_test", _Above)
    with pytest.raises(ValueError, match="unknown detector"):
        EntropyWatch("nope")
    # per="policy": one detector for every sample, whatever the cell
    w = EntropyWatch(lambda: _Above(0.5), per="policy")
    w.feed(0.9, 1, 0, 0)
    w.feed(0.9, 2, 1, 0)
    assert [d.cell for d in w.detections] == [None, None]


def test_the_kernel_keeps_its_compiled_set_and_says_so() -> None:
    from pydantic import ValidationError

    from dynrl_cli.config import DetectorConfig

    registry.register_detector("above_test", _Above, replace=True)
    with pytest.raises(ValidationError, match="Python detector.*compiled detectors"):
        DetectorConfig(kind="above_test")
    with pytest.raises(ValidationError, match="macd"):  # an unknown name: the usual message
        DetectorConfig(kind="nothing")
    assert DetectorConfig(kind="adwin").kind == "adwin"

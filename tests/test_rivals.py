"""Page-Hinkley and ADWIN agree with river's implementations on seeded streams."""

from __future__ import annotations

import random

import numpy as np
import pytest

from dynrl_cli.agents.rivals import Adwin, PageHinkley

drift = pytest.importorskip("river.drift")


def _streams() -> dict[str, list[float]]:
    rng = random.Random(12345)
    g = np.random.default_rng(0)
    return {
        "river-doc": rng.choices([0, 1], k=1000) + rng.choices(range(4, 8), k=1000),
        "normal-shift": list(np.r_[g.normal(0.2, 0.05, 3000), g.normal(0.5, 0.05, 2000)]),
        "entropy-like": list(np.clip(0.9 * np.exp(-np.arange(4000) / 800)
                                     + g.normal(0, 0.03, 4000), 0, 1)),
        "uniform": list(g.random(5000)),
        "steps": list(np.repeat(g.random(40), 200)),
    }


def _hits(det: object, stream: list[float]) -> list[int]:
    out = []
    for i, x in enumerate(stream):
        det.update(x)  # type: ignore[attr-defined]
        if det.drift_detected:  # type: ignore[attr-defined]
            out.append(i)
    return out


@pytest.mark.parametrize("name", list(_streams()))
@pytest.mark.parametrize("mode", ["up", "down", "both"])
def test_page_hinkley_matches_river(name: str, mode: str) -> None:
    s = _streams()[name]
    assert _hits(PageHinkley(mode=mode), s) == _hits(drift.PageHinkley(mode=mode), s)


@pytest.mark.parametrize("name", list(_streams()))
def test_adwin_matches_river(name: str) -> None:
    s = _streams()[name]
    ours = _hits(Adwin(), s)
    assert ours == _hits(drift.ADWIN(), s)
    if name in ("river-doc", "normal-shift", "steps"):
        assert ours  # these streams do change


def test_adwin_reports_the_direction() -> None:
    det = Adwin()
    ups = []
    for x in [0.2] * 1000 + [0.8] * 500:
        if det.update(x):
            ups.append(det.direction)
    assert ups and ups[0] == 1
    det = Adwin()
    downs = [det.direction for x in [0.8] * 1000 + [0.2] * 500 if det.update(x)]
    assert downs and downs[0] == -1


def test_bad_parameters() -> None:
    with pytest.raises(ValueError, match="mode"):
        PageHinkley(mode="sideways")
    with pytest.raises(ValueError, match="delta"):
        Adwin(delta=2.0)

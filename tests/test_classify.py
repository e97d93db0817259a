"""The paper's classification on synthetic entropy curves of known type."""

from __future__ import annotations

import numpy as np
import pytest

from dynrl_cli.analysis.classify import ClassifyParams, classify, find_rise, learning_phases

T = 3000
TAU = 400.0  # entropy decays as 0.25 + 0.7 exp(-e / TAU) without change


def learning(seed: int = 0, noise: float = 0.01) -> np.ndarray:
    e = np.arange(T)
    return 0.25 + 0.7 * np.exp(-e / TAU) + np.random.default_rng(seed).normal(0.0, noise, T)


def with_step(h: np.ndarray, at: int, height: float) -> np.ndarray:
    out = h.copy()
    out[at:] += height
    return np.minimum(out, 1.0)


def with_ramp(h: np.ndarray, start: int, length: int, height: float) -> np.ndarray:
    ramp = np.clip((np.arange(T) - start) / length, 0.0, 1.0) * height
    return h + ramp


REF = learning(seed=99)


def test_phases_follow_the_share_of_the_entropy_drop() -> None:
    ph = learning_phases(REF)
    # p(e) = 1 - exp(-e / TAU): a third at TAU ln 1.5 = 162, two thirds at TAU ln 3 = 439
    assert ph.metaphase_start == pytest.approx(TAU * np.log(1.5), abs=15)
    assert ph.anaphase_start == pytest.approx(TAU * np.log(3.0), abs=15)
    assert [ph.of(e) for e in (0, 100, 200, 400, 500, 10 * T)] == ["i", "i", "ii", "ii", "iii", "iii"]


def test_no_rise_after_the_start_is_type_b() -> None:
    c = classify(learning(seed=1), start=1000, end=1175, reference=REF)
    assert c.label == "(b)"
    assert not c.rise.influenced


def test_an_abrupt_rise_is_impulse_like() -> None:
    h = with_step(learning(seed=2), at=1600, height=0.3)
    c = classify(h, start=1500, end=1675, reference=REF)
    assert c.label == "(a)(1)(iii)"
    # the centred moving average (10 episodes) sees a step up to 5 episodes early
    assert 1595 <= c.rise.t_ec <= 1605
    assert c.rise.amount == pytest.approx(0.3, abs=0.03)


def test_repeated_impulses_stay_type_1() -> None:
    h = with_step(with_step(learning(seed=3), at=1520, height=0.15), at=1640, height=0.15)
    c = classify(h, start=1500, end=1675, reference=REF)
    assert c.label == "(a)(1)(iii)"
    assert c.rise.t_ec < 1530


def test_a_slow_continued_rise_is_type_2() -> None:
    # +0.3 over the 175 episodes of the change: about 0.0017 per episode, below the
    # burst threshold, but a clear rise in total
    h = with_ramp(learning(seed=4), start=1500, length=175, height=0.3)
    c = classify(h, start=1500, end=1675, reference=REF)
    assert c.label == "(a)(2)(iii)"
    assert c.rise.duration > 100
    assert c.rise.impulse_share < 0.5


@pytest.mark.parametrize(("start", "phase"), [(50, "i"), (250, "ii"), (1500, "iii")])
def test_the_phase_is_that_of_the_first_rise(start: int, phase: str) -> None:
    h = with_step(learning(seed=5), at=start + 5, height=0.3)
    c = classify(h, start=start, end=start + 175, reference=REF)
    assert c.label == f"(a)(1)({phase})"


def test_rises_before_the_start_or_after_the_window_do_not_count() -> None:
    h = with_step(learning(seed=6), at=800, height=0.3)
    assert classify(h, start=1000, end=1100, reference=REF).label == "(b)"
    late = with_step(learning(seed=6), at=1400, height=0.3)
    p = ClassifyParams(post=100)
    assert classify(late, start=1000, end=1100, reference=REF, params=p).label == "(b)"
    assert classify(late, start=1000, end=1100, reference=REF,
                    params=ClassifyParams(post=400)).rise.influenced


def test_the_rise_threshold_scales_with_the_noise() -> None:
    quiet = find_rise(learning(seed=7, noise=0.002), 1500, 1675)
    loud = find_rise(learning(seed=7, noise=0.05), 1500, 1675)
    assert quiet.threshold == pytest.approx(ClassifyParams().rise_floor)
    assert loud.threshold > 2 * quiet.threshold
    assert loud.slope_threshold > 5 * quiet.slope_threshold
    # a 0.1 step is found in the quiet curve but is within the noise of the loud one
    assert find_rise(with_step(learning(seed=7, noise=0.002), 1600, 0.1), 1500, 1675).influenced
    assert not find_rise(with_step(learning(seed=7, noise=0.05), 1600, 0.03), 1500, 1675).influenced


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="metaphase_at"):
        ClassifyParams(metaphase_at=0.7, anaphase_at=0.5)
    with pytest.raises(ValueError):
        ClassifyParams(smooth=0)
    with pytest.raises(ValueError):
        ClassifyParams(impulse_share=1.5)


def _fixed_set_case(gap: int) -> tuple[object, list[object]]:
    """Two runs in a 2 x 2 room whose snapshots every ``gap`` episodes hold uniform Q-values
    (entropy 1) until episode 20 and then a sure action in state 0 only (entropy 0 there)."""
    from types import SimpleNamespace

    from dynrl_cli.analysis.groups import Group

    t, n_states = 40, 4
    eps = np.arange(0, t, gap)
    q = np.zeros((eps.size, n_states, 8))
    q[eps >= 20, 0, 0] = 10.0
    snaps = {"a": {"episodes": eps, "q": q, "detections": np.zeros((eps.size, n_states))}, "b": None}
    snaps["b"] = snaps["a"]
    aff = np.array([True, False, False, False])
    res = SimpleNamespace(snapshot=snaps.get, affected=lambda kind, lp=None: aff, config={"agent": {"tau": 0.1}})
    flat = np.full((2, t), 0.5)  # the recorded visited-state mean: flat, no rise at all
    g = Group("PD", "extend", 10, 5, (), np.array([0, 1]), ["a", "b"], np.zeros((2, t)), np.zeros((2, t)),
              np.zeros((2, t), dtype=bool), flat, "macd")
    return res, [g]


def test_entropy_over_a_fixed_set_of_states_from_snapshots(monkeypatch: pytest.MonkeyPatch) -> None:
    from dynrl_cli.analysis import classification as C

    res, groups = _fixed_set_case(gap=5)
    g = groups[0]
    monkeypatch.setattr(C, "reachable_states", lambda res, g: np.ones(4, dtype=bool))
    all_h = C.entropy_curves(res, g, "all", max_gap=10)  # type: ignore[arg-type]
    aff_h = C.entropy_curves(res, g, "affected", max_gap=10)  # type: ignore[arg-type]
    assert all_h is not None and aff_h is not None
    # one of four states becomes sure at the snapshot of episode 20: 1 -> 0.75, linear in between
    np.testing.assert_allclose(all_h[0, [0, 15, 20, 39]], [1.0, 1.0, 0.75, 0.75], atol=1e-12)
    np.testing.assert_allclose(all_h[0, 17], 1.0 - 0.25 * 2 / 5)
    np.testing.assert_allclose(aff_h[0, [15, 20]], [1.0, 0.0], atol=1e-12)
    # visited is the recorded column itself
    assert C.entropy_curves(res, g, "visited", 10) is g.entropy  # type: ignore[arg-type]
    typed = C.classify_groups(groups, ClassifyParams(smooth=1, post=30), res)  # type: ignore[arg-type]
    assert typed[0].basis == "all" and set(typed[0].others or {}) == {"affected", "visited"}
    np.testing.assert_allclose(typed[0].data, all_h)


def test_sparse_snapshots_fall_back_to_the_visited_mean(monkeypatch: pytest.MonkeyPatch) -> None:
    from dynrl_cli.analysis import classification as C

    res, groups = _fixed_set_case(gap=20)
    monkeypatch.setattr(C, "reachable_states", lambda res, g: np.ones(4, dtype=bool))
    assert C.entropy_curves(res, groups[0], "all", max_gap=10) is None  # type: ignore[arg-type]
    notes: list[str] = []
    typed = C.classify_groups(groups, ClassifyParams(), res, notes)  # type: ignore[arg-type]
    assert typed[0].basis == "visited" and "record.snapshot_episodes" in notes[0]
    rows = C.classification_rows(typed, [])
    assert rows[0]["entropy_basis"] == "visited" and rows[0]["type_all"] == ""
    with pytest.raises(ValueError, match="entropy"):
        ClassifyParams(entropy="some")

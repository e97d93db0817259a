"""The adaptation metrics on small arrays with answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynrl_cli.analysis import metrics as M


def brute_smooth(x: np.ndarray, w: int) -> np.ndarray:
    t = x.shape[-1]
    return np.stack([x[..., max(0, e - (w - 1) // 2): min(t, e + w // 2 + 1)].mean(axis=-1)
                     for e in range(t)], axis=-1)


@pytest.mark.parametrize("t", [1, 2, 5, 9, 40])
@pytest.mark.parametrize("w", [1, 2, 3, 4, 7, 50])
def test_smooth_is_a_centred_moving_average_cut_at_the_ends(t: int, w: int) -> None:
    x = np.random.default_rng(t * 100 + w).normal(size=(3, t))
    np.testing.assert_allclose(M.smooth(x, w), brute_smooth(x, w), atol=1e-12)


def test_smooth_keeps_a_constant_and_does_not_alias_its_input() -> None:
    x = np.full(10, 4.0)
    s = M.smooth(x, 1)
    s[0] = 0.0
    assert x[0] == 4.0
    np.testing.assert_allclose(M.smooth(x, 5), x)


def test_derivative_starts_at_zero() -> None:
    np.testing.assert_array_equal(M.derivative(np.array([1.0, 3.0, 2.0])), [0.0, 2.0, -1.0])


def test_levels_and_window_mean() -> None:
    x = np.arange(10.0)
    assert M.pre_change_level(x, start=5, window=2) == pytest.approx(3.5)  # episodes 3, 4
    assert M.pre_change_level(x, start=5, window=100) == pytest.approx(2.0)  # clipped to 0..4
    assert math.isnan(float(M.pre_change_level(x, start=0)))
    assert M.final_level(x, tail=3) == pytest.approx(8.0)
    np.testing.assert_allclose(M.window_mean(np.stack([x, 2 * x]), 0, 2), [0.5, 1.0])


def test_peak_after_the_change_ignores_earlier_values() -> None:
    x = np.array([100.0, 5, 5, 9, 30, 12, 30, 6])
    assert M.peak_after(x, 2) == 30.0
    assert M.peak_episode(x, 2) == 4.0  # the first of the tied maxima
    assert math.isnan(float(M.peak_after(x, 8)))


def recovery_curve() -> np.ndarray:
    # 10 episodes at 10 steps, change window 10..19 at 50, a linear decline over 20..29 from
    # 50 to 20, then 20 episodes at 20: final level 20
    return np.concatenate([np.full(10, 10.0), np.full(10, 50.0), np.linspace(50, 20, 10), np.full(20, 20.0)])


def test_recovery_against_a_fixed_level() -> None:
    c = recovery_curve()
    # threshold 1.1 * 20 = 22; the decline passes 50 - 30/9 * k <= 22 first at k = 9 (episode 29)
    assert M.recovery_episodes(c, change_end=20, reference=20.0, tol=0.10) == 9.0
    # a looser tolerance recovers earlier: 1.5 * 20 = 30 first reached at k = 6.0 (50 - 20 = 30)
    assert M.recovery_episodes(c, 20, 20.0, tol=0.5) == 6.0
    # a level the curve never comes back to: never
    assert M.recovery_episodes(c, 20, 10.0) == math.inf


def test_recovery_must_stay_below_the_threshold() -> None:
    c = np.array([9.0, 50, 10, 10, 50, 10, 10, 10])  # dips back at 2 but rises again at 4
    assert M.recovery_episodes(c, 1, 10.0, tol=0.1) == 4.0  # from episode 5 on, 5 - 1
    assert M.recovery_episodes(np.full(5, 3.0), 1, 3.0) == 0.0
    assert math.isnan(float(M.recovery_episodes(c, 8, 10.0)))
    batch = np.stack([c, np.full(8, 10.0)])
    np.testing.assert_array_equal(M.recovery_episodes(batch, 1, np.array([10.0, 10.0])), [4.0, 0.0])


def test_excess_over_the_optimum_counts_only_what_lies_above_it() -> None:
    c = np.array([100.0, 20, 30, 25, 15, 20])
    # from episode 1, optimum 20: 0 + 10 + 5 + 0 + 0
    assert M.excess_over(c, 1, 20.0) == 15.0
    # a per-episode optimum (e.g. 10 before the closure at episode 3, then 20), two runs
    opt = np.array([10.0, 10, 10, 20, 20, 20])
    np.testing.assert_allclose(M.excess_over(np.stack([c, c + 1]), 1, opt), [10 + 20 + 5, 11 + 21 + 6 + 1])
    assert math.isnan(float(M.excess_over(c, 6, 20.0)))


def test_the_area_no_longer_rewards_settling_worse() -> None:
    # two methods alike until the change; B settles 4 steps per episode worse afterwards.
    t, s = 400, 100
    a = np.r_[np.full(s, 20.0), np.linspace(80, 40, 100), np.full(t - s - 100, 40.0)]
    b = a.copy()
    b[s + 100:] += 4.0
    opt = np.r_[np.full(s, 15.0), np.full(t - s, 34.0)]
    # against the common optimum, B's worse level costs it 4 x 200 episodes more
    assert M.excess_over(b, s, opt) - M.excess_over(a, s, opt) == 800.0
    # the old definition (each curve against its own final level) made B look better:
    own = [float(np.clip(x[s:] - x[-100:].mean(), 0, None).sum()) for x in (a, b)]
    assert own[1] < own[0]


def test_excess_vs_control_is_the_signed_difference_after_the_start() -> None:
    c = np.array([[5.0, 5, 9, 7], [5.0, 5, 4, 5]])
    ctl = np.array([[5.0, 5, 5, 5], [5.0, 5, 5, 5]])
    np.testing.assert_allclose(M.excess_vs(c, ctl, 2), [6.0, -1.0])


def test_policy_entropy_is_normalised() -> None:
    q = np.array([[1.0, 1.0, 1.0, 1.0], [10.0, 0.0, 0.0, 0.0]])
    h = M.policy_entropy(q, 0.1)
    assert h[0] == pytest.approx(1.0) and h[1] == pytest.approx(0.0, abs=1e-12)
    # two equal best actions out of four: log 2 / log 4
    assert M.policy_entropy(np.array([5.0, 5.0, -50.0, -50.0]), 0.1) == pytest.approx(0.5)


def test_false_detections_and_truncated_are_counts_before_the_start() -> None:
    det = np.array([[0, 1, 0, 2, 5, 0], [0, 0, 0, 0, 1, 1]])
    np.testing.assert_array_equal(M.false_detections(det, 4), [3.0, 0.0])
    np.testing.assert_array_equal(M.false_detections(det, 0), [0.0, 0.0])
    tr = np.array([[True, False, True], [False, False, False]])
    np.testing.assert_array_equal(M.truncated_episodes(tr), [2.0, 0.0])


def test_greedy_changed_ignores_states_never_learned() -> None:
    qb = np.array([[5.0, 5.0], [1.0, 2.0], [3.0, 1.0], [5.0, 5.0]])
    qa = np.array([[5.0, 5.0], [2.0, 1.0], [3.0, 1.0], [1.0, 2.0]])
    assert M.greedy_changed(qb, qa).tolist() == [False, True, False, True]


def test_detection_delay_with_a_snapshot_every_episode_is_exact() -> None:
    t, s = 30, 4
    affected = np.array([False, True, True, False])
    per_state = np.zeros((t, s))
    per_state[11, 0] = 1  # unaffected, before the affected one
    per_state[15, 2] = 1
    per_state[20, 1] = 2
    delay = M.detection_delay(np.arange(t), per_state.cumsum(axis=0), affected, per_state.sum(axis=1), start=10)
    assert delay == 5.0


def test_detection_delay_between_sparse_snapshots() -> None:
    affected = np.array([False, True])
    eps = np.array([9, 20, 29])
    cum = np.array([[1, 0], [1, 2], [3, 2]])  # the affected state gained 2 in (9, 20]
    per_ep = np.zeros(30)
    per_ep[3] = 1  # before the change: ignored
    per_ep[14] = 2
    assert M.detection_delay(eps, cum, affected, per_ep, start=10) == 4.0
    # no affected detection after the baseline snapshot: NaN
    cum2 = np.array([[1, 1], [4, 1], [6, 1]])
    assert math.isnan(M.detection_delay(eps, cum2, affected, per_ep, start=10))
    # no snapshot before the start: the baseline is 0, window starts at the change
    assert M.detection_delay(np.array([20, 29]), cum[1:], affected, per_ep, start=10) == 4.0


def test_bootstrap_mean_contains_the_mean_and_is_deterministic() -> None:
    v = np.random.default_rng(3).normal(10.0, 2.0, size=20)
    a = M.bootstrap_mean(v, n_resamples=2000, seed=7)
    b = M.bootstrap_mean(v, n_resamples=2000, seed=7)
    assert a == b
    assert a.estimate == pytest.approx(v.mean())
    assert a.lo < a.estimate < a.hi
    # about 2 standard errors each side
    se = v.std(ddof=1) / np.sqrt(v.size)
    assert 1.5 * se < a.estimate - a.lo < 2.5 * se
    assert M.bootstrap_mean(v, seed=8) != a


def test_bootstrap_mean_edge_cases() -> None:
    assert M.bootstrap_mean(np.full(5, 2.0)) == M.Interval(2.0, 2.0, 2.0)
    assert M.bootstrap_mean(np.array([np.nan, 4.0, np.nan])).estimate == 4.0
    assert math.isnan(M.bootstrap_mean(np.array([np.nan])).estimate)


def test_curve_stat_matches_the_per_run_bootstrap_for_a_linear_statistic() -> None:
    curves = np.random.default_rng(0).normal(size=(12, 50))
    iv = M.bootstrap_curve_stat(curves, lambda c: M.window_mean(c, 10, 30), n_resamples=500, seed=1)
    per_run = M.bootstrap_mean(M.window_mean(curves, 10, 30), n_resamples=500, seed=1)
    assert iv.estimate == pytest.approx(per_run.estimate)
    assert iv.lo == pytest.approx(per_run.lo) and iv.hi == pytest.approx(per_run.hi)


def test_curve_stat_peak_interval_brackets_the_estimate() -> None:
    rng = np.random.default_rng(5)
    curves = 10 + rng.normal(size=(20, 100))
    curves[:, 40:60] += 30
    iv = M.bootstrap_curve_stat(curves, lambda c: M.peak_after(M.smooth(c, 5), 20), n_resamples=400,
                                seed=0, block=64)
    assert iv.lo <= iv.estimate <= iv.hi
    assert 39 < iv.estimate < 42
    assert iv == M.bootstrap_curve_stat(curves, lambda c: M.peak_after(M.smooth(c, 5), 20),
                                        n_resamples=400, seed=0, block=64)


def test_percentile_interval_handles_never() -> None:
    r = np.array([1.0, 2.0, np.inf, np.inf, 3.0, np.nan])
    lo, hi = M.percentile_interval(r, 0.5)
    assert lo == 2.0 and hi == math.inf


def test_curve_band_is_ordered_and_degenerates_for_one_run() -> None:
    curves = np.random.default_rng(2).normal(size=(6, 40))
    mean, lo, hi = M.curve_band(curves, 5, n_resamples=300, seed=0)
    np.testing.assert_allclose(mean, M.smooth(curves.mean(0), 5))
    assert np.all(lo <= mean + 1e-12) and np.all(mean <= hi + 1e-12)
    assert np.all(hi - lo > 0)
    m1, lo1, hi1 = M.curve_band(curves[:1], 5)
    np.testing.assert_array_equal(lo1, m1)
    np.testing.assert_array_equal(hi1, m1)


# --- detection scores against the ground truth -----------------------------------------

def test_change_window_per_kind() -> None:
    assert M.change_window("extend", 10, 5) == (10, 215)
    assert M.change_window("abrupt", 10, 5) == (10, 210)
    assert M.change_window("goal", 10, 5, post=3) == (10, 13)
    assert M.change_window("retract", 10, 5, hold=20, post=3) == (10, 43)  # 10 + 2*5 + 20 + 3
    assert M.change_window("none", 10, 5) == (10, 10)
    with pytest.raises(ValueError, match="unknown change kind"):
        M.change_window("sideways", 10, 5)


def scoring_example() -> tuple[np.ndarray, np.ndarray]:
    # 6 states, 1, 2 and 4 affected; the change window is episodes [10, 20)
    affected = np.array([False, True, True, False, True, False])
    events = np.array([
        [3, 0], [7, 1],           # before the change: false alarms, not in the window
        [12, 3],                  # in the window, unaffected (first detection in the window)
        [14, 2], [15, 2], [18, 1],  # affected: the first at 14, state 2 twice counts once
        [25, 4],                  # after the window: counted by nothing
    ], dtype=np.int32)
    return events, affected


def test_score_detections_known_answer() -> None:
    events, affected = scoring_example()
    sc = M.score_detections(events, affected, (10, 20))
    # detected in the window D = {1, 2, 3}; affected A = {1, 2, 4}; D & A = {1, 2}
    assert sc.detected_states == 3 and sc.hits == 2
    assert sc.precision == pytest.approx(2 / 3)
    assert sc.recall == pytest.approx(2 / 3)
    assert sc.f1 == pytest.approx(2 * 2 / (3 + 3))
    assert sc.delay == 4.0  # episode 14 - t_ES 10; the unaffected detection at 12 does not count
    # the order of the log does not matter
    assert M.score_detections(events[::-1], affected, (10, 20)) == sc


def test_score_detections_without_detections_or_truth() -> None:
    affected = np.array([True, False, True])
    none = M.score_detections(np.zeros((0, 2), dtype=np.int32), affected, (5, 9))
    assert math.isnan(none.precision) and none.recall == 0.0 and none.f1 == 0.0
    assert math.isnan(none.delay)
    no_truth = M.score_detections(np.array([[6, 1]]), np.zeros(3, dtype=bool), (5, 9))
    assert no_truth.precision == 0.0 and math.isnan(no_truth.recall) and math.isnan(no_truth.f1)
    with pytest.raises(ValueError, match="states"):
        M.score_detections(np.array([[6, 3]]), affected, (5, 9))
    with pytest.raises(ValueError, match="shape"):
        M.score_detections(np.array([6, 1, 2]), affected, (5, 9))


def test_score_detections_with_an_overflowed_log() -> None:
    events, affected = scoring_example()
    # the log is complete before episode 16 only: set scores unknown, the delay (14) stands
    sc = M.score_detections(events, affected, (10, 20), complete_until=16)
    assert math.isnan(sc.precision) and math.isnan(sc.recall) and math.isnan(sc.f1)
    assert sc.delay == 4.0
    # complete only before 13: the first affected detection may be missing
    assert math.isnan(M.score_detections(events, affected, (10, 20), complete_until=13).delay)
    # complete beyond the window: nothing is lost
    assert M.score_detections(events, affected, (10, 20), complete_until=30) == \
        M.score_detections(events, affected, (10, 20))


def test_false_alarm_rate_is_per_1000_episodes_before_the_change() -> None:
    det = np.array([[0, 1, 0, 2, 5, 0], [0, 0, 0, 0, 1, 1]])
    np.testing.assert_allclose(M.false_alarm_rate(det, 4), [3 / 4 * 1000, 0.0])
    np.testing.assert_allclose(M.false_alarm_rate(det, 100), [8 / 6 * 1000, 2 / 6 * 1000])  # cut to T
    assert np.isnan(M.false_alarm_rate(det, 0)).all()
    # the synthetic log above: two detections in the 10 episodes before the change
    events, _ = scoring_example()
    per_episode = np.bincount(events[:, 0], minlength=30)
    assert M.false_alarm_rate(per_episode, 10) == pytest.approx(200.0)


def test_rank_is_a_competition_rank() -> None:
    np.testing.assert_array_equal(M.rank([3.0, 1.0, 3.0, math.inf]), [2.0, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(M.rank([0.5, 0.9, 0.9], higher_is_better=True), [3.0, 1.0, 1.0])
    r = M.rank([math.nan, 2.0, 1.0])
    assert math.isnan(r[0]) and r[1:].tolist() == [2.0, 1.0]

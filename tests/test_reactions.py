"""Reactions to a detection, the tabular model and Dyna: hand-computed expectations on the
compiled helpers (dynrl_cli.agents.reactions), then their wiring in the engine."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import PAPER_LAYOUT

from dynrl_cli.agents import reactions as R
from dynrl_cli.experiment.engine import Engine, RunResult, WorldSpec
from dynrl_cli.experiment.spec import RunSpec, make_spec
from dynrl_cli.world.layout import load_layout

NX = NY = 20
S, A = NX * NY, 8
LAYOUT = load_layout(PAPER_LAYOUT)


def _cell(i: int, j: int) -> int:
    return j * NX + i


def _slot(**settings: int | float) -> tuple[np.ndarray, ...]:
    """One slot's reaction arrays: Q with distinct values, everything else empty."""
    Q = np.arange(S * A, dtype=float).reshape(1, S, A) / 100.0 + 1.0
    pol_ok = np.ones((1, S), dtype=np.int8)
    rxi = np.zeros((1, R.N_RXI), dtype=np.int64)
    rxf = np.zeros((1, R.N_RXF))
    rxf[0, R.RXF_HSCALE] = 1.0
    for k, v in settings.items():
        if k.startswith("RXF_"):
            rxf[0, getattr(R, k)] = v
        else:
            rxi[0, getattr(R, k)] = v
    rcnt = np.zeros((1, S), dtype=np.int64)
    m_s2 = np.full((1, S, A), R.UNSEEN, dtype=np.int64)
    m_r = np.zeros((1, S, A))
    prio = np.zeros((1, S * A))
    return Q, pol_ok, rxi, rxf, rcnt, m_s2, m_r, prio


def _detect(arrs: tuple[np.ndarray, ...], s: int) -> None:
    Q, pol_ok, rxi, rxf, rcnt, m_s2, m_r, prio = arrs
    R.on_detection(NX, NY, Q, pol_ok, rxi, rxf, rcnt, m_s2, m_r, prio, 0, s, 0.9)


def _changed_rows(before: np.ndarray, after: np.ndarray) -> set[int]:
    return {int(s) for s in np.flatnonzero((before != after).any(axis=2)[0])}


# --- reset rules ---------------------------------------------------------------------------

@pytest.mark.parametrize(("rule", "expect"), [
    ("mean", 2.5), ("zero", 0.0), ("q_init", 5.0), ("min", -1.0)])
def test_reset_rules(rule: str, expect: float) -> None:
    q = np.array([-1.0, 0.0, 4.0, 7.0, 2.0, 3.0, 1.0, 4.0])  # mean 20 / 8 = 2.5
    R.reset_row(q, R.RESETS[rule], 5.0)
    assert q.tolist() == [expect] * 8


def test_reset_none_leaves_the_row() -> None:
    q = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    R.reset_row(q, R.RESET_NONE, 5.0)
    assert q.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]


# --- scopes --------------------------------------------------------------------------------

def test_radius_one_resets_exactly_the_cells_around_s() -> None:
    arrs = _slot(RX_ON=R.ON_REACT, RX_RESET=R.RESET_ZERO, RX_SCOPE=R.SCOPE_RADIUS, RX_RADIUS=1)
    before = arrs[0].copy()
    _detect(arrs, _cell(5, 7))
    ring = {_cell(i, j) for i in (4, 5, 6) for j in (6, 7, 8)}
    assert _changed_rows(before, arrs[0]) == ring
    assert (arrs[0][0, sorted(ring)] == 0.0).all()
    assert set(np.flatnonzero(arrs[1][0] == 0).tolist()) == ring  # exactly their caches cleared


def test_radius_is_cut_by_the_room_edge_and_radius_two_is_a_5x5_square() -> None:
    arrs = _slot(RX_ON=R.ON_REACT, RX_RESET=R.RESET_ZERO, RX_SCOPE=R.SCOPE_RADIUS, RX_RADIUS=1)
    before = arrs[0].copy()
    _detect(arrs, _cell(0, 0))
    assert _changed_rows(before, arrs[0]) == {_cell(0, 0), _cell(1, 0), _cell(0, 1), _cell(1, 1)}
    arrs = _slot(RX_ON=R.ON_REACT, RX_RESET=R.RESET_MIN, RX_SCOPE=R.SCOPE_RADIUS, RX_RADIUS=2)
    before = arrs[0].copy()
    _detect(arrs, _cell(10, 10))
    assert _changed_rows(before, arrs[0]) == {_cell(i, j) for i in range(8, 13)
                                              for j in range(8, 13)}
    assert arrs[0][0, _cell(8, 8)].tolist() == [before[0, _cell(8, 8)].min()] * 8


def test_greedy_in_resets_s_and_the_neighbours_whose_greedy_action_enters_it() -> None:
    arrs = _slot(RX_ON=R.ON_REACT, RX_RESET=R.RESET_ZERO, RX_SCOPE=R.SCOPE_GREEDY_IN)
    Q = arrs[0]
    i, j = 6, 6
    Q[0, :, :] = 1.0
    Q[0, :, 4] = 2.0  # every cell's greedy action: west (pi)
    # three neighbours point into (6, 6): (5, 6) east (a=0), (6, 5) north (a=2),
    # (7, 7) south-west (a=5); (7, 6) points west into it already (its default, a=4)
    for (ci, cj), a in (((5, 6), 0), ((6, 5), 2), ((7, 7), 5)):
        Q[0, _cell(ci, cj), a] = 3.0
    before = Q.copy()
    _detect(arrs, _cell(i, j))
    expect = {_cell(6, 6), _cell(5, 6), _cell(6, 5), _cell(7, 7), _cell(7, 6)}
    assert _changed_rows(before, Q) == expect


def test_state_scope_with_mean_is_the_papers_reset() -> None:
    arrs = _slot(RX_ON=R.ON_REACT)
    before = arrs[0].copy()
    s = _cell(3, 3)
    _detect(arrs, s)
    assert _changed_rows(before, arrs[0]) == {s}
    assert arrs[0][0, s].tolist() == [before[0, s].mean()] * 8


# --- exploration boost and bonus -----------------------------------------------------------

def _select(arrs: tuple[np.ndarray, ...], last: np.ndarray, s: int, tau: float, u: float,
            now: int) -> tuple[int, np.ndarray]:
    """The action drawn and the weights it was drawn from."""
    Q, pol_ok, rxi, rxf, rcnt = arrs[:5]
    pol = np.zeros((1, S, A + 3))
    a = R.select_action(Q, pol, pol_ok, rxi, rxf, rcnt, last, 0, s, tau, u, now)
    return a, pol[0, s, :A].copy()


def test_boost_temperature_decays_linearly_over_the_visits() -> None:
    on = R.ON_REACT | R.ON_SELECT
    arrs = _slot(RX_ON=on, RX_RESET=R.RESET_NONE, RX_DUR=4, RXF_BOOST_TAU=1.0)
    s = _cell(2, 9)
    _detect(arrs, s)
    Q, pol_ok, rcnt = arrs[0], arrs[1], arrs[4]
    assert rcnt[0, s] == 4 and rcnt[0].sum() == 4
    last = np.zeros((1, S, A), dtype=np.int64)
    q = Q[0, s]
    for k, t in enumerate([1.0, 0.775, 0.55, 0.325]):  # 0.1 + 0.9 * (4 - k) / 4
        assert R.boost_temperature(0.1, 1.0, 4 - k, 4) == pytest.approx(t)
        _, got = _select(arrs, last, s, 0.1, 0.5, 0)
        assert np.allclose(got, np.exp((q - q.max()) / (0.1 + 0.9 * (4 - k) / 4)), rtol=1e-12)
        assert rcnt[0, s] == 3 - k and pol_ok[0, s] == 0
    assert rcnt[0, s] == 0  # back to tau: the kernel draws through the policy cache again


def test_boost_counted_in_episodes_decays_per_episode_not_per_visit() -> None:
    on = R.ON_REACT | R.ON_SELECT | R.ON_EPDECAY
    arrs = _slot(RX_ON=on, RX_RESET=R.RESET_NONE, RX_DUR=3, RX_UNIT=R.UNIT_EPISODES,
                 RXF_BOOST_TAU=0.4)
    s = _cell(9, 9)
    _detect(arrs, s)
    last = np.zeros((1, S, A), dtype=np.int64)
    for _ in range(5):
        _select(arrs, last, s, 0.1, 0.3, 0)
    assert arrs[4][0, s] == 3
    R.decay_episode(arrs[4], 0)
    R.decay_episode(arrs[4], 0)
    assert arrs[4][0, s] == 1
    R.decay_episode(arrs[4], 0)
    R.decay_episode(arrs[4], 0)
    assert arrs[4][0, s] == 0


def test_bonus_is_kappa_sqrt_steps_since_last_tried() -> None:
    assert R.bonus_value(0.5, 100, 36) == 0.5 * 8.0
    on = R.ON_REACT | R.ON_SELECT | R.ON_TRACK
    arrs = _slot(RX_ON=on, RX_RESET=R.RESET_NONE, RX_DUR=2, RXF_BONUS=0.5)
    s = _cell(4, 4)
    _detect(arrs, s)
    last = np.zeros((1, S, A), dtype=np.int64)
    last[0, s] = [100, 99, 96, 91, 84, 75, 64, 51]  # now = 100: tau = 0, 1, 4, ..., 49
    q = arrs[0][0, s]
    v = q + 0.5 * np.sqrt(100 - last[0, s])
    _, got = _select(arrs, last, s, 0.1, 0.5, 100)
    assert np.allclose(got, np.exp((v - v.max()) / 0.1), rtol=1e-12)
    # the largest bonus (0.5 * 7, action 7) dominates: its weight is 1, the others' sum
    # exp(-5.1) + exp(-10.2) + ... < 0.007, so u = 0.5 draws action 7
    assert _select(arrs, last, s, 0.1, 0.5, 100)[0] == 7
    assert arrs[4][0, s] == 0  # two visits: the bonus is over


# --- prioritised sweeping ------------------------------------------------------------------

def _chain() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4-state, 2-action model: action 0 moves 0 -> 1 -> 2 -> goal (reward 10 from 2),
    action 1 stays. Q = 0."""
    Qb = np.zeros((4, 2))
    m_s2 = np.full((4, 2), R.UNSEEN, dtype=np.int64)
    m_r = np.zeros((4, 2))
    m_s2[0, 0], m_s2[1, 0], m_s2[2, 0] = 1, 2, R.TERMINAL
    m_r[2, 0] = 10.0
    m_s2[1, 1] = 1  # a self-loop
    return Qb, m_s2, m_r


def test_prioritised_sweeping_updates_predecessors_in_priority_order() -> None:
    Qb, m_s2, m_r = _chain()
    prio = np.zeros(8)
    prio[2 * 2 + 0] = 10.0  # (2, 0) queued at |10 - 0|
    log = np.zeros(10, dtype=np.int64)
    pol_ok = np.ones(4, dtype=np.int8)
    n = R.sweep(Qb, pol_ok, m_s2, m_r, prio, 10, 0.5, 0.9, 1e-3, log)
    # (2,0): Q = 0.5 * 10 = 5; queues (1,0) at 0.9 * 5 = 4.5.
    # (1,0): Q = 0.5 * 4.5 = 2.25; queues (0,0) at 0.9 * 2.25 = 2.025 and the self-loop
    #        (1,1) at 0.9 * 2.25 = 2.025: equal, the lower index (0,0) = 0 goes first.
    # (0,0): Q = 1.0125; nothing leads into 0.
    # (1,1): Q = 0.5 * 2.025 = 1.0125; re-queues (0,0) at |0.9 * 2.25 - 1.0125| = 1.0125
    #        and (1,1) at |2.025 - 1.0125| = 1.0125: (0,0) first, and so on.
    assert log[:5].tolist() == [4, 2, 0, 3, 0]
    assert n == 10
    assert Qb[2, 0] == 5.0 and Qb[1, 0] == 2.25
    assert pol_ok[3] == 1 and pol_ok[:3].tolist() == [0, 0, 0]


def test_sweeping_stops_when_nothing_is_above_theta() -> None:
    Qb, m_s2, m_r = _chain()
    prio = np.zeros(8)
    prio[4] = 10.0
    log = np.zeros(10, dtype=np.int64)
    n = R.sweep(Qb, np.ones(4, dtype=np.int8), m_s2, m_r, prio, 10, 1.0, 0.9, 5.0, log)
    # alpha 1: (2,0) -> 10, queues (1,0) at 9 > 5; (1,0) -> 9: (0,0) and (1,1) at 8.1;
    # (0,0) -> 8.1: none; (1,1) -> 8.1: (0,0) and (1,1) at |8.1 - 8.1| = 0, below theta
    assert log[:n].tolist() == [4, 2, 0, 3] and n == 4
    assert Qb[:, 0].tolist() == pytest.approx([8.1, 9.0, 10.0, 0.0], abs=1e-12)


def test_replan_on_detection_queues_the_pairs_leading_into_the_detected_state() -> None:
    arrs = _slot(RX_ON=R.ON_REACT | R.ON_MODEL, RX_RESET=R.RESET_ZERO, RX_REPLAN=1,
                 RXF_THETA=1e-6)
    Q, pol_ok, rxi, rxf, rcnt, m_s2, m_r, prio = arrs
    s, p1, p2 = _cell(5, 5), _cell(4, 5), _cell(5, 4)
    m_s2[0, p1, 0] = s  # east from (4, 5) leads into s
    m_s2[0, p2, 2] = s  # north from (5, 4) too
    _detect(arrs, s)
    # Q(s, .) is now 0: targets 0 + 0.9 * 0, priorities |Q(p, a)|
    expect = {p1 * A + 0: Q[0, p1, 0], p2 * A + 2: Q[0, p2, 2]}
    assert {int(k): float(prio[0, k]) for k in np.flatnonzero(prio[0])} == expect
    q_p2 = Q[0, p2, 2]
    R.replan(Q, pol_ok, rxi, rxf, m_s2, m_r, prio, 0, 0.5, 0.9)
    # one update: the larger priority, (4, 5) east (the later cell has larger Q-values)
    assert Q[0, p1, 0] == pytest.approx(0.5 * expect[p1 * A + 0])
    assert Q[0, p2, 2] == q_p2 and not prio.any()


# --- Dyna-Q and Dyna-Q+ planning -----------------------------------------------------------

def _dyna(model: int, n: int, **f: float) -> tuple[np.ndarray, ...]:
    Q = np.zeros((1, 4, 2))
    pol_ok = np.ones((1, 4), dtype=np.int8)
    rxi = np.zeros((1, R.N_RXI), dtype=np.int64)
    on = R.ON_MODEL | R.ON_PLAN | (R.ON_TRACK if model == R.MODEL_DYNA_QPLUS else 0)
    rxi[0, R.RX_ON], rxi[0, R.RX_MODEL], rxi[0, R.RX_PLAN_N] = on, model, n
    rxf = np.zeros((1, R.N_RXF))
    rxf[0, R.RXF_KAPPA] = f.get("kappa", 0.0)
    last = np.zeros((1, 4, 2), dtype=np.int64)
    m_s2 = np.full((1, 4, 2), R.UNSEEN, dtype=np.int64)
    m_r = np.zeros((1, 4, 2))
    obs = np.zeros((1, 8), dtype=np.int64)
    punif = np.zeros((1, 64))
    return Q, pol_ok, rxi, rxf, last, m_s2, m_r, obs, punif


def _step(d: tuple[np.ndarray, ...], s: int, a: int, r: float, s2: int, term: bool,
          now: int, u: list[float]) -> None:
    Q, pol_ok, rxi, rxf, last, m_s2, m_r, obs, punif = d
    c = int(rxi[0, R.RX_PCUR])
    punif[0, c:c + len(u)] = u
    R.after_step(Q, pol_ok, rxi, rxf, last, m_s2, m_r, obs, punif, 0, s, a, r, s2, term, now,
                 0.5, 0.9)


def test_dyna_q_learns_the_last_outcome_and_plans_from_observed_pairs() -> None:
    d = _dyna(R.MODEL_DYNA_Q, 1)
    Q, _, rxi, _, _, m_s2, m_r, obs, _ = d
    _step(d, 2, 0, 10.0, 3, True, 1, [0.3])  # observed (2,0) -> goal; planned (2,0): Q = 5
    assert m_s2[0, 2, 0] == R.TERMINAL and m_r[0, 2, 0] == 10.0 and Q[0, 2, 0] == 5.0
    _step(d, 1, 0, 0.0, 2, False, 2, [0.2])  # pairs [(2,0), (1,0)]: u 0.2 -> (2,0): 7.5
    assert obs[0, :2].tolist() == [4, 2] and rxi[0, R.RX_NOBS] == 2
    assert Q[0, 2, 0] == 7.5 and Q[0, 1, 0] == 0.0
    _step(d, 1, 0, 0.0, 2, False, 3, [0.7])  # same pair again: not re-listed; u 0.7 -> (1,0)
    assert rxi[0, R.RX_NOBS] == 2
    assert Q[0, 1, 0] == pytest.approx(0.5 * 0.9 * 7.5) and rxi[0, R.RX_PCUR] == 3
    _step(d, 1, 0, 0.0, 0, False, 4, [0.7])  # the model keeps the last outcome: 1,0 -> 0
    assert m_s2[0, 1, 0] == 0
    assert Q[0, 1, 0] == pytest.approx(0.5 * 0.9 * 7.5 * 0.5)  # target 0 + 0.9 * max Q(0, .)


def test_dyna_q_plus_plans_untried_actions_with_the_bonus() -> None:
    d = _dyna(R.MODEL_DYNA_QPLUS, 1, kappa=0.1)
    Q, _, rxi, _, last, m_s2, m_r, obs, _ = d
    # real step (1,0) -> 2 at step 16; plan u = 0.75: visited states [1] x 2 actions,
    # k = int(0.75 * 2) = 1: (1, 1), never tried: back to 1, reward 0 + 0.1 * sqrt(16 - 0)
    _step(d, 1, 0, 0.0, 2, False, 16, [0.75])
    assert obs[0, 0] == 1 and rxi[0, R.RX_NOBS] == 1 and last[0, 1, 0] == 16
    assert Q[0, 1, 1] == pytest.approx(0.5 * (0.4 + 0.9 * 0.0))
    # u = 0.1: k = int(0.1 * 2 states * 2) = 0: (1, 0), tried at 16, now 25:
    # reward 0 + 0.1 * sqrt(9), next 2 (Q 0)
    _step(d, 2, 1, 0.0, 2, False, 25, [0.1])
    assert rxi[0, R.RX_NOBS] == 2 and obs[0, 1] == 2
    assert Q[0, 1, 0] == pytest.approx(0.5 * 0.3)
    assert m_s2[0, 1, 1] == R.UNSEEN  # planning does not write the model


def test_planning_window_opens_on_detection_and_closes_after_plan_episodes() -> None:
    d = _dyna(R.MODEL_DYNA_Q, 1)
    Q, pol_ok, rxi, rxf, last, m_s2, m_r, obs, punif = d
    rxi[0, R.RX_PLAN_WIN] = 2
    rxi[0, R.RX_ON] |= R.ON_REACT
    _step(d, 2, 0, 10.0, 3, True, 1, [0.3])  # window closed: the model learns, no planning
    assert m_s2[0, 2, 0] == R.TERMINAL and rxi[0, R.RX_NOBS] == 1
    assert Q[0, 2, 0] == 0.0 and rxi[0, R.RX_PCUR] == 0
    rcnt = np.zeros((1, 4), dtype=np.int64)
    prio = np.zeros((1, 8))
    R.on_detection(2, 2, Q, pol_ok, rxi, rxf, rcnt, m_s2, m_r, prio, 0, 3, 0.9)
    assert rxi[0, R.RX_PLAN_LEFT] == 3  # the detection's episode, then 2 more
    _step(d, 2, 0, 10.0, 3, True, 2, [0.3])
    assert Q[0, 2, 0] == 5.0
    for left in (2, 1, 0, 0):
        R.new_episode(rxi, rcnt, 0)
        assert rxi[0, R.RX_PLAN_LEFT] == left
    _step(d, 2, 0, 10.0, 3, True, 3, [0.3])
    assert Q[0, 2, 0] == 5.0  # closed again


# --- the engine ----------------------------------------------------------------------------

def _spec(key: str, seed: int, settings: dict) -> RunSpec:
    args = {"episodes": 14, "change.start_episode": 5, "change.duration_episodes": 4,
            "max_steps": 4000, **settings}
    return make_spec(key, seed, args, snapshot_episodes=(4, 13))


def _run(specs: list[RunSpec], n_slots: int) -> dict[str, RunResult]:
    return {r.spec.key: r for r in Engine(WorldSpec(LAYOUT), n_slots=n_slots).run(specs)}


def _same(a: RunResult, b: RunResult) -> bool:
    return (np.array_equal(a.steps, b.steps) and np.array_equal(a.detections, b.detections)
            and np.array_equal(a.entropy, b.entropy, equal_nan=True)
            and np.array_equal(a.snapshot_q, b.snapshot_q))


_REACTIVE = {"agent.method": "PD", "detector.sample": "all", "detector.theta_m": 0.0}
PROBES = [
    _spec("dynaq0", 3, {"agent.method": "DynaQ", "agent.planning_steps": 0}),
    _spec("ql", 3, {"agent.method": "QL"}),
    _spec("dynaq", 3, {"agent.method": "DynaQ", "agent.planning_steps": 7}),
    _spec("dynaq+", 4, {"agent.method": "DynaQPlus", "agent.planning_steps": 3, "agent.kappa": 0.01}),
    _spec("radius", 5, {"reaction": {"scope": "radius", "reset": "zero"}, **_REACTIVE}),
    _spec("boost", 5, {"reaction": {"boost_tau": 0.5, "duration": 5}, **_REACTIVE}),
    _spec("bonus", 6, {"reaction": {"bonus_kappa": 0.05, "duration_unit": "episodes", "duration": 2},
                       **_REACTIVE}),
    _spec("replan", 6, {"reaction": {"replan_steps": 30, "scope": "greedy_in"}, **_REACTIVE}),
    _spec("oracle", 7, {"agent.method": "PD", "detector.kind": "oracle",
                        "reaction": {"replan_steps": 200, "reset": "min"}}),
    _spec("planwin", 8, {"reaction": {"plan_steps": 4, "plan_episodes": 3}, **_REACTIVE}),
]


@pytest.fixture(scope="module")
def probes() -> dict[str, RunResult]:
    return _run(PROBES, 9)


def test_dyna_q_without_planning_is_q_learning_record_for_record(
        probes: dict[str, RunResult]) -> None:
    a, b = probes["dynaq0"], probes["ql"]
    assert _same(a, b) and np.array_equal(a.wall_end_x, b.wall_end_x)
    assert not _same(probes["dynaq"], b)  # planning changes the run


def test_every_reaction_changes_the_run_and_detects(probes: dict[str, RunResult]) -> None:
    from dynrl_cli.config import ReactionConfig

    paper = _run([p.with_settings({"reaction": ReactionConfig().model_dump()}, key=p.key + "-paper")
                  for p in PROBES[4:]], 5)
    for p in PROBES[4:]:
        assert probes[p.key].detections.sum() > 0, p.key
        assert not _same(probes[p.key], paper[p.key + "-paper"]), p.key


def test_reacting_runs_are_identical_alone_and_in_a_batch(probes: dict[str, RunResult]) -> None:
    for p in PROBES[2:]:
        alone = _run([p], 1)[p.key]
        assert _same(alone, probes[p.key]), p.key


def test_policy_cache_stays_true_to_the_q_table_under_every_reaction() -> None:
    from dynrl_cli.agents.qlearning import policy_entropy
    from dynrl_cli.experiment import kernel as K

    eng = Engine(WorldSpec(LAYOUT), n_slots=len(PROBES))
    done = list(eng.run([dataclasses.replace(p, snapshot_episodes=()) for p in PROBES]))
    assert len(done) == len(PROBES)
    checked = 0
    for b in range(len(PROBES)):
        tau = eng.pf[b, K.PF_TAU]
        for s in np.flatnonzero(eng.pol_ok[b]):
            q = eng.Q[b, s]
            w = np.array([math.exp((v - q.max()) / tau) for v in q])
            assert np.array_equal(eng.pol[b, s, :A], w)
            h = eng.pol[b, s, A + K.POL_H]
            if h == h:
                assert h == policy_entropy(q.copy(), tau)
            checked += 1
    assert checked > 100


def test_oracle_reset_to_zero_with_radius_zero_hits_exactly_the_affected_states() -> None:
    # one step per episode: the snapshot after the oracle's episode shows its reset, bar
    # the one pair that episode's step updated
    spec = make_spec("o", 0, {"agent.method": "PD", "detector.kind": "oracle", "episodes": 4,
                              "change.start_episode": 3, "max_steps": 1,
                              "reaction": {"reset": "zero", "scope": "radius", "radius": 0}},
                     snapshot_episodes=(3,))
    eng = Engine(WorldSpec(LAYOUT), n_slots=1)
    res = next(iter(eng.run([spec])))
    aff = eng.affected_mask("extend")
    q = res.snapshot_q[0]
    zero_rows = (q == 0.0).sum(axis=1)
    assert (zero_rows[aff] >= A - 1).all()
    assert (zero_rows[~aff] == 0).all()
    assert res.detections[3] == aff.sum()


def test_entropy_in_nats_is_the_normalised_detector_with_theta_m_times_ln_8() -> None:
    # MACD is linear in its input: scaling the entropy and theta_m alike detects alike
    base = _spec("n", 2, {"agent.method": "PD", "detector.sample": "all", "episodes": 30,
                          "detector.theta_m": 0.002})
    runs = _run([base, base.with_settings({"detector.entropy": "nats",
                                           "detector.theta_m": 0.002 * math.log(8)}, key="nats"),
                 base.with_settings({"detector.entropy": "nats"}, key="nats-raw"),
                 base.with_settings({"detector.entropy": "bits", "detector.theta_m": 0.006},
                                    key="bits")], 4)
    assert runs["n"].detections.sum() > 0
    assert np.array_equal(runs["nats"].steps, runs["n"].steps)
    assert np.array_equal(runs["nats"].detections, runs["n"].detections)
    assert np.array_equal(runs["bits"].detections, runs["n"].detections)
    # unscaled theta_m is a smaller hurdle on the larger scale: more detections
    assert runs["nats-raw"].detections.sum() > runs["n"].detections.sum()
    # the recorded entropy stays normalised
    assert np.array_equal(runs["nats"].entropy, runs["n"].entropy, equal_nan=True)


def test_goal_bootstrap_lifts_q_above_the_reward(corridor_layout: object) -> None:
    # eq. 1 read literally at the goal: target 10 + 0.9 * Q(goal cell) = 10 + 0.9 * 5
    lay = load_layout(corridor_layout)  # type: ignore[arg-type]
    specs = [make_spec(g, 0, {"episodes": 200, "world.heading_noise_rad": 0.0, "change.kind": "none",
                              "agent.method": "QL", "agent.goal_target": g}, snapshot_episodes=(199,))
             for g in ("reward", "bootstrap")]
    res = {r.spec.key: r for r in Engine(WorldSpec(lay), n_slots=2).run(specs)}
    assert res["reward"].snapshot_q.max() <= 10.0 + 1e-9
    assert res["bootstrap"].snapshot_q.max() > 10.5


# every reaction setting (the config's reaction section), each set away from its default
_REACTION_ALT = {"reset": "zero", "scope": "radius", "radius": 3, "boost_tau": 0.5,
                 "bonus_kappa": 0.1, "duration": 7, "duration_unit": "episodes",
                 "replan_steps": 4, "replan_theta": 0.1, "plan_steps": 5, "plan_episodes": 7}


def test_identity_ignores_what_a_method_does_not_read() -> None:
    from dynrl_cli.config import ReactionConfig
    from dynrl_cli.experiment.spec import identity

    assert sorted(_REACTION_ALT) == sorted(ReactionConfig().model_dump())
    ql = make_spec("", 0, {"agent.method": "QL"})
    assert identity(ql.with_settings({"reaction.reset": "zero", "detector.entropy": "bits",
                                      "agent.planning_steps": 9, "agent.kappa": 0.5})) == identity(ql)
    pd = ql.with_settings({"agent.method": "PD"})
    for f, v in _REACTION_ALT.items():
        assert identity(pd.with_settings({f"reaction.{f}": v})) != identity(pd), f
    assert identity(pd.with_settings({"detector.entropy": "bits"})) != identity(pd)
    dq = ql.with_settings({"agent.method": "DynaQ"})
    assert identity(dq) != identity(ql)
    assert identity(dq.with_settings({"agent.kappa": 0.5})) == identity(dq)
    assert identity(dq.with_settings({"agent.planning_steps": 3})) != identity(dq)
    dqp = ql.with_settings({"agent.method": "DynaQPlus"})
    for f in ("planning_steps", "kappa"):
        assert identity(dqp.with_settings({f"agent.{f}": 3})) != identity(dqp), f
    # what every method reads counts for each
    for spec in (ql, pd, dq, dqp):
        assert identity(spec.with_settings({"agent.tau": 0.2})) != identity(spec)
        assert identity(spec.with_settings({"change.start_episode": 7})) != identity(spec)


def test_new_config_fields_keep_old_config_hashes() -> None:
    from dynrl_cli.config import RunConfig, config_hash

    old = RunConfig()
    assert config_hash(old, "x") == config_hash(
        RunConfig.model_validate({"reaction": {"reset": "mean"}, "agent": {"kappa": 0.001}}), "x")
    assert config_hash(old, "x") != config_hash(
        RunConfig.model_validate({"reaction": {"reset": "zero"}}), "x")
    assert config_hash(old, "x") != config_hash(
        RunConfig.model_validate({"detector": {"entropy": "bits"}}), "x")


# --- the study's configs -------------------------------------------------------------------

REPO_CONFIGS = PAPER_LAYOUT.parents[1]


@pytest.mark.parametrize("name", ["reactions", "oracle", "baselines", "gradual", "readings"])
def test_study_sweeps_validate(name: str) -> None:
    from typing import get_args

    from dynrl_cli.config import DetectorConfig
    from dynrl_cli.experiment.sweep import load_sweep

    path = REPO_CONFIGS / "react" / f"{name}.yaml"
    closure = "closure" in get_args(DetectorConfig.model_fields["oracle_at"].annotation)
    if "oracle_at: closure" in path.read_text() and not closure:
        pytest.skip("detector.oracle_at: closure is not in this schema yet")
    runs = load_sweep(path).runs()
    assert len(runs) == int(path.read_text().split(" runs of 2500")[0].rsplit("= ", 1)[1])
    assert {r.spec.episodes for r in runs} == {2500}
    assert {r.spec.seed for r in runs} == set(range(20))


def test_react_config_is_ours_and_uses_a_real_detector() -> None:
    from dynrl_cli.config import load_run_config

    text = (REPO_CONFIGS / "react.yaml").read_text()
    assert text.startswith("# OURS, NOT THE PAPER'S")
    cfg, _ = load_run_config(REPO_CONFIGS / "react.yaml")
    assert cfg.agent.method == "PD" and cfg.detector.kind not in ("oracle", "periodic", "random")
    assert cfg.change.start_episode == 1500 and cfg.episodes == 2500

"""Change kinds, baselines (oracle, periodic), rival detectors in the engine, and the
detector options of the fidelity study."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import PAPER_LAYOUT

import dynrl_cli  # noqa: F401
from dynrl_cli.agents.detector import DI_NMACD
from dynrl_cli.experiment import kernel as K
from dynrl_cli.experiment.engine import Engine, WorldSpec
from dynrl_cli.experiment.spec import RunSpec, make_spec
from dynrl_cli.world.layout import load_layout
from dynrl_cli.world.physics import MAX_SLOTS
from dynrl_cli.world.schedule import progress

LAYOUT = load_layout(PAPER_LAYOUT)


def test_schedules_of_each_kind() -> None:
    assert [progress("abrupt", e, 10, 175) for e in (0, 9, 10, 11, 999)] == [0, 0, 1, 1, 1]
    # retract: up over 4 episodes from 10, hold 3, down over 4
    r = [progress("retract", e, 10, 4, hold=3) for e in range(8, 24)]
    assert r == [0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 1, 0.75, 0.5, 0.25, 0, 0, 0]
    assert all(progress("goal", e, 10, 175) == 0 for e in range(0, 400, 7))
    assert all(progress("none", e, 10, 175) == 0 for e in range(0, 400, 7))


def _run(specs: list[RunSpec], layout: object = LAYOUT) -> dict[str, object]:
    eng = Engine(WorldSpec(layout), n_slots=min(MAX_SLOTS, len(specs)))  # type: ignore[arg-type]
    return {r.spec.key: r for r in eng.run(specs)}


def test_wall_follows_each_kind_in_the_engine() -> None:
    specs = [make_spec(k, 0, {"episodes": 8, "change.kind": k, "change.start_episode": 2,
                              "change.duration_episodes": 2, "change.hold_episodes": 1,
                              "agent.method": "QL", "max_steps": 3000})
             for k in ("extend", "abrupt", "retract", "goal", "none")]
    res = _run(specs)
    walls = {k: r.wall_end_x.tolist() for k, r in res.items()}  # type: ignore[attr-defined]
    assert walls["extend"] == [350, 350, 350, 425, 500, 500, 500, 500]
    assert walls["abrupt"] == [350, 350, 500, 500, 500, 500, 500, 500]
    assert walls["retract"] == [350, 350, 350, 425, 500, 500, 425, 350]
    assert walls["goal"] == walls["none"] == [350] * 8


def test_goal_kind_moves_the_reward() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", change_kind="goal", change_start_episode=1,
                   heading_noise_rad=0.0)
    env.reset(seed=0)
    term = False
    for _ in range(15):  # straight up the right side reaches the old goal
        _, r, term, _, _ = env.step(2)
    assert term and r == 10.0
    env.reset()  # episode 1: the goal is now the top-left corner
    for _ in range(15):
        _, r, term, _, _ = env.step(2)
    assert not term
    for _ in range(20):  # then along the top wall to the left
        _, r, term, _, _ = env.step(4)
        if term:
            break
    assert term and r == 10.0


def test_oracle_resets_exactly_the_affected_states_at_the_change_start() -> None:
    eng = Engine(WorldSpec(LAYOUT), n_slots=1)
    mask = eng.affected_mask("extend")
    assert mask.sum() > 50
    spec = make_spec("o", 0, {"episodes": 6, "detector.kind": "oracle", "change.start_episode": 3,
                              "change.duration_episodes": 2, "max_steps": 3000}, snapshot_episodes=(2, 3))
    res = next(iter(eng.run([spec])))
    # one reset per affected state, all in episode 3, none before or after
    assert res.detections.tolist() == [0, 0, 0, int(mask.sum()), 0, 0]
    assert np.array_equal(res.snapshot_detections[1] > 0, mask)
    assert (res.snapshot_detections[0] == 0).all()
    # the event log names each reset: (episode 3, state) for every affected state
    assert res.events[:, 0].tolist() == [3] * int(mask.sum())
    assert sorted(res.events[:, 1].tolist()) == np.flatnonzero(mask).tolist()
    # and directly: begin_episode at the change start sets each affected Q(s, .) to its mean
    rng = np.random.default_rng(0)
    eng._load(0, spec)
    eng.Q[0] = rng.random(eng.Q[0].shape)
    before = eng.Q[0].copy()
    eng.si[0, K.SI_EPISODE] = 3
    K.begin_episode(eng.g, eng._state(), 0, None)
    after = eng.Q[0]
    assert np.allclose(after[mask], before[mask].mean(axis=1, keepdims=True))
    assert np.array_equal(after[~mask], before[~mask])


def test_periodic_resets_every_state_each_period() -> None:
    spec = make_spec("p", 0, {"episodes": 7, "detector.kind": "periodic", "detector.period_episodes": 3,
                              "max_steps": 3000})
    res = _run([spec])["p"]
    S = LAYOUT.n_states
    assert res.detections.tolist() == [0, 0, 0, S, 0, 0, S]  # type: ignore[attr-defined]


def test_rival_detectors_run_in_the_engine(corridor_layout: Path) -> None:
    # In a static corridor without noise the entropy of each state only falls as the agent
    # learns: two-sided tests see that fall, one-sided ("up") tests see nothing.
    lay = load_layout(corridor_layout)

    def dets(detector: dict[str, object]) -> int:
        spec = make_spec("r", 1, {"episodes": 200, "change.kind": "none", "world.heading_noise_rad": 0.0,
                                  "detector": detector})
        return int(next(iter(Engine(WorldSpec(lay), n_slots=1).run([spec]))).detections.sum())

    assert dets({"kind": "adwin", "adwin": {"direction": "both"}}) > 0
    assert dets({"kind": "adwin", "adwin": {"direction": "up"}}) == 0
    assert dets({"kind": "page_hinkley", "page_hinkley": {"mode": "both", "threshold": 1.0}}) > 0
    assert dets({"kind": "page_hinkley", "page_hinkley": {"mode": "both", "threshold": 1e9}}) == 0


@pytest.mark.parametrize("kind", ["page_hinkley", "adwin"])
def test_rival_detectors_do_not_depend_on_the_batch(kind: str) -> None:
    spec = make_spec(kind, 1, {"episodes": 6, "detector.kind": kind, "change.start_episode": 2,
                               "change.duration_episodes": 2, "max_steps": 5000,
                               "detector.page_hinkley.threshold": 0.2,
                               "detector.adwin.direction": "both"})
    r1 = _run([spec])[kind]
    r2 = _run([make_spec("other", 5, {"episodes": 3, "max_steps": 3000}), spec])[kind]
    assert np.array_equal(r1.steps, r2.steps)  # type: ignore[attr-defined]
    assert np.array_equal(r1.detections, r2.detections)  # type: ignore[attr-defined]


def test_sample_all_feeds_every_step(corridor_layout: Path) -> None:
    lay = load_layout(corridor_layout)
    counts = {}
    for sample in ("greedy", "all"):
        eng = Engine(WorldSpec(lay), n_slots=1)
        spec = make_spec(sample, 0, {"episodes": 20, "detector.theta_t": 1, "detector.sample": sample,
                                     "change.kind": "none", "world.heading_noise_rad": 0.0,
                                     "detector.theta_m": 10.0})  # theta_m: never detect
        res = next(iter(eng.run([spec])))
        counts[sample] = (int(eng.dint[0, :, DI_NMACD].sum()), int(res.steps.sum()))
    # with theta_t = 1 every sample makes one MACD value: all steps vs greedy steps only
    assert counts["all"][0] == counts["all"][1]
    assert counts["greedy"][0] < counts["greedy"][1]


def test_reset_target_incoming() -> None:
    eng = Engine(WorldSpec(LAYOUT), n_slots=1)
    rng = np.random.default_rng(1)
    Q = rng.random((1, 400, 8))
    before = Q.copy()
    s = 10 * 20 + 10  # cell (10, 10)
    pol_ok = np.ones((1, 400), dtype=np.int8)
    K._reset_state(eng.g, Q, pol_ok, 0, s, K.TARGET_INCOMING)
    assert np.allclose(Q[0, s], before[0, s].mean())
    changed = {(int(c), int(a)) for c, a in zip(*np.nonzero(~np.isclose(Q[0], before[0])), strict=True)}
    # each of the 8 neighbours changed exactly in the action pointing into (10, 10)
    offsets = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    expected = {((10 - dj) * 20 + (10 - di), a) for a, (di, dj) in enumerate(offsets)}
    assert changed - {(s, a) for a in range(8)} == expected
    for c, a in expected:
        assert Q[0, c, a] == pytest.approx(before[0, c].mean())
    # the policy cache of exactly the changed states is marked stale
    assert set(np.flatnonzero(pol_ok[0] == 0).tolist()) == {s} | {c for c, _ in expected}


def test_oracle_at_the_end_of_a_gradual_change() -> None:
    eng = Engine(WorldSpec(LAYOUT), n_slots=1)
    n = int(eng.affected_mask("extend").sum())
    spec = make_spec("o", 0, {"episodes": 7, "detector.kind": "oracle", "detector.oracle_at": "end",
                              "change.start_episode": 2, "change.duration_episodes": 3,
                              "max_steps": 3000})
    res = next(iter(eng.run([spec])))
    assert res.detections.tolist() == [0, 0, 0, 0, 0, n, 0]  # at t_EE = 5
    abrupt = make_spec("a", 0, {"episodes": 4, "detector.kind": "oracle", "detector.oracle_at": "end",
                                "change.kind": "abrupt", "change.start_episode": 2,
                                "change.duration_episodes": 3, "max_steps": 3000})
    res = next(iter(eng.run([abrupt])))
    assert res.detections.tolist() == [0, 0, n, 0]  # an abrupt change ends where it starts


def test_env_retract_follows_the_engine_schedule() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", change_kind="retract", change_start_episode=1,
                   change_duration_episodes=2, change_hold_episodes=1)
    walls = [env.reset(seed=0)[1]["wall_end_x"]] + [env.reset()[1]["wall_end_x"] for _ in range(6)]
    assert walls == [350.0, 350.0, 425.0, 500.0, 500.0, 425.0, 350.0]

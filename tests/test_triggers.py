"""Triggers without a detector (random, periodic, oracle) firing reactions, and the
``plan_updates`` record checked against an independent count of the kernel's planning."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_LAYOUT

from dynrl_cli.agents import reactions as R
from dynrl_cli.experiment.engine import Engine, RunResult, WorldSpec, trigger_draws
from dynrl_cli.experiment.spec import RunSpec, make_spec
from dynrl_cli.world.layout import load_layout

LAYOUT = load_layout(PAPER_LAYOUT)
E = 24


def _spec(key: str, seed: int, settings: dict) -> RunSpec:
    args = {"episodes": E, "change.start_episode": 6, "change.duration_episodes": 4,
            "max_steps": 3000, "agent.method": "PD", **settings}
    return make_spec(key, seed, args, snapshot_episodes=(E - 1,))


def _window(fired: np.ndarray, width: int) -> np.ndarray:
    """Episodes a planning window opened at the start of the ``fired`` episodes covers:
    the trigger's episode and ``width`` more, a later trigger re-opening it."""
    on = np.zeros(E, dtype=bool)
    for e in np.flatnonzero(fired):
        on[e:e + width + 1] = True
    return on


class CountingEngine(Engine):
    """The engine with an independent count of Dyna's planning updates: each update uses
    one uniform of the run's planning stream, so the updates of a run are the uniforms
    used from each of its planning blocks (the block's cursor when the block is replaced,
    and when the run ends)."""

    def __init__(self, *args: object, **kw: object) -> None:
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.used: dict[str, int] = {}

    def _refill(self, b: int, spent_only: bool = False) -> None:
        spec = self._specs[b]
        n = int(self.rxi[b, R.RX_PLEN])
        cur = int(self.rxi[b, R.RX_PCUR])
        if spec is not None and n > 0 and cur + int(self.rxi[b, R.RX_PLAN_N]) > n:
            self.used[spec.key] = self.used.get(spec.key, 0) + cur
        super()._refill(b, spent_only)

    def _harvest(self, b: int) -> RunResult:
        spec = self._specs[b]
        assert spec is not None
        self.used[spec.key] = self.used.get(spec.key, 0) + int(self.rxi[b, R.RX_PCUR])
        return super()._harvest(b)


WINDOW = {"reset": "none", "plan_steps": 3, "plan_episodes": 2}
SPECS = [
    _spec("random", 1, {"detector": {"kind": "random", "rate": 0.2}, "reaction": WINDOW}),
    _spec("periodic", 2, {"detector": {"kind": "periodic", "period_episodes": 7},
                          "reaction": WINDOW}),
    _spec("oracle-start", 3, {"detector": {"kind": "oracle", "oracle_at": "start"},
                              "reaction": {**WINDOW, "plan_episodes": 5}}),
    _spec("random-none", 4, {"detector": {"kind": "random", "rate": 0.5},
                             "reaction": {"reset": "none"}}),
    _spec("ql-4", 4, {"agent.method": "QL"}),
    _spec("ph-window", 5, {"detector": {"kind": "page_hinkley", "sample": "all"},
                           "reaction": {"plan_steps": 4, "plan_episodes": 3}}),
    _spec("dynaq", 6, {"agent.method": "DynaQ", "agent.planning_steps": 2}),
    _spec("dynaq+", 7, {"agent.method": "DynaQPlus", "agent.planning_steps": 3}),
    _spec("random-replan", 8, {"detector": {"kind": "random", "rate": 0.3},
                               "reaction": {"reset": "none", "replan_steps": 50}}),
    _spec("periodic-zero", 9, {"detector": {"kind": "periodic", "period_episodes": 23},
                               "reaction": {"reset": "zero"}}),
]


@pytest.fixture(scope="module")
def runs() -> tuple[dict[str, RunResult], dict[str, int]]:
    eng = CountingEngine(WorldSpec(LAYOUT), n_slots=len(SPECS))
    res = {r.spec.key: r for r in eng.run(SPECS)}
    return res, eng.used


def test_random_trigger_fires_where_its_own_stream_says(runs: tuple) -> None:
    res = runs[0]["random"]
    fired = trigger_draws(1, E, 0.2)
    assert 0 < fired.sum() < E
    # every state fires (the reaction's scope is the whole room) in the drawn episodes
    assert np.array_equal(res.detections, np.where(fired, LAYOUT.n_states, 0))
    on = _window(fired, 2)
    assert np.array_equal(res.plan_updates, np.where(on, 3 * res.steps, 0))


def test_random_stream_is_a_new_child_that_leaves_the_others_unchanged(runs: tuple) -> None:
    a = np.random.SeedSequence(1, spawn_key=(3,))
    want = np.random.Generator(np.random.PCG64(a)).random(E) < 0.2
    assert np.array_equal(trigger_draws(1, E, 0.2), want)
    # a trigger with reset none and nothing else changes no value: the run is QL's
    none, ql = runs[0]["random-none"], runs[0]["ql-4"]
    assert none.detections.sum() > 0
    assert np.array_equal(none.steps, ql.steps)
    assert np.array_equal(none.snapshot_q, ql.snapshot_q)


def test_periodic_trigger_honours_the_reaction(runs: tuple) -> None:
    res = runs[0]["periodic"]
    fired = np.array([e > 0 and e % 7 == 0 for e in range(E)])
    assert np.array_equal(res.detections, np.where(fired, LAYOUT.n_states, 0))
    assert np.array_equal(res.plan_updates, np.where(_window(fired, 2), 3 * res.steps, 0))
    # reset zero at episode 23 (the last): every row of Q is 0 but the pairs updated after
    z = runs[0]["periodic-zero"]
    q = z.snapshot_q[0]
    assert z.detections[23] == LAYOUT.n_states
    assert ((q == 0.0).all(axis=1).sum() >= LAYOUT.n_states - z.steps[23])


def test_oracle_at_start_opens_a_window_of_any_length(runs: tuple) -> None:
    res = runs[0]["oracle-start"]
    fired = np.arange(E) == 6
    assert res.detections[6] > 0 and res.detections.sum() == res.detections[6]
    assert np.array_equal(res.plan_updates, np.where(_window(fired, 5), 3 * res.steps, 0))


def test_replanning_trigger_counts_its_sweeps(runs: tuple) -> None:
    res = runs[0]["random-replan"]
    fired = trigger_draws(8, E, 0.3)
    assert np.all(res.plan_updates[~fired] == 0)
    assert np.all(res.plan_updates[fired] <= 50)
    assert res.plan_updates[fired][1:].min() > 0  # the model knows transitions after episode 0


def test_plan_updates_equal_the_updates_counted_from_the_planning_stream(runs: tuple) -> None:
    res, used = runs
    for key in ("random", "periodic", "oracle-start", "ph-window", "dynaq", "dynaq+"):
        assert res[key].plan_updates.sum() > 0, key
        assert int(res[key].plan_updates.sum()) == used[key], key
    assert res["dynaq"].plan_updates.tolist() == (2 * res["dynaq"].steps).tolist()
    for key in ("ql-4", "random-none", "periodic-zero"):
        assert res[key].plan_updates.sum() == 0, key


def test_plan_updates_reach_the_run_file_and_the_summaries(tmp_path, runs: tuple) -> None:
    from dynrl_cli.experiment.runner import result_table
    from dynrl_cli.experiment.summary import summarize

    res = runs[0]["ph-window"]
    t = result_table(res, "h")
    assert t.column("plan_updates").to_pylist() == res.plan_updates.tolist()
    rows = summarize(t)
    assert rows[0]["plan_updates"] == int(res.plan_updates.sum())
    assert rows[0]["total_steps"] == int(res.steps.sum())

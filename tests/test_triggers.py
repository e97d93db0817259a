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


# --- the model detector --------------------------------------------------------------------

def _model(min_count: int = 20, rare: float = 0.05, drift: float = 0.5, threshold: float = 2.0
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mcnt = np.zeros((1, 2, 1, R.N_OUTCOMES + 1))
    rxi = np.zeros((1, R.N_RXI), dtype=np.int64)
    rxf = np.zeros((1, R.N_RXF))
    rxi[0, R.RX_MMIN] = min_count
    rxf[0, R.RXF_MRARE], rxf[0, R.RXF_MDRIFT], rxf[0, R.RXF_MTHRESH] = rare, drift, threshold
    return mcnt, rxi, rxf


def test_outcome_bins_are_the_next_cells_direction_or_the_goal() -> None:
    nx = 20
    s = 5 * nx + 5
    assert R.outcome_bin(nx, s, s, False) == 4  # stayed
    assert R.outcome_bin(nx, s, s + 1, False) == 7  # di = +1, dj = 0
    assert R.outcome_bin(nx, s, s - nx - 1, False) == 0  # di = dj = -1
    assert R.outcome_bin(nx, s, s + nx, False) == 5
    assert R.outcome_bin(nx, s, s + 1, True) == R.N_OUTCOMES - 1


def test_model_detector_fires_when_a_surprise_repeats_and_then_forgets_the_pair() -> None:
    mcnt, rxi, rxf = _model()

    def step(o: int) -> bool:
        return bool(R.model_contradiction(mcnt, rxi, rxf, 0, 0, 0, o))

    def g() -> float:
        return float(mcnt[0, 0, 0, R.N_OUTCOMES])

    assert not any(step(7) for _ in range(20))  # the pair's usual outcome; 19 tries before
    assert mcnt[0, 0, 0, 7] == 20 and g() == 0.0  # the last, nothing could surprise
    assert not step(4) and g() == 1.0  # 0 of 20 tries had it: a surprise, CUSUM 1
    assert not step(7) and g() == 0.5  # a usual step takes the drift off
    assert not any(step(7) for _ in range(11)) and g() == 0.0
    assert not step(4) and g() == 1.0  # 1 of 33 tries < 5 %: still a surprise
    assert not step(4) and g() == 0.5  # 2 of 34 > 5 %: no longer
    assert not step(1) and g() == 1.5  # a new outcome (0 of 35)
    assert step(1)  # and again (1 of 36): 2.5 >= 2, a detection; the pair forgets
    assert mcnt[0, 0, 0].tolist() == [0, 1] + [0] * (R.N_OUTCOMES - 1)
    assert not any(step(2) for _ in range(19))  # fewer than min_count tries: no surprise
    assert mcnt[0, 1].sum() == 0  # the other state untouched


def test_model_detector_fires_a_planning_window_in_the_engine() -> None:
    # the wall closes the short way at once (abrupt): the blocked moves surprise the model
    base = {"episodes": 300, "change.start_episode": 150, "max_steps": 3000,
            "agent.method": "PD", "change.kind": "abrupt",
            "detector": {"kind": "model", "model": {"min_count": 10, "threshold": 2}},
            "reaction": {"reset": "none", "plan_steps": 2, "plan_episodes": 1}}
    for res in Engine(WorldSpec(LAYOUT), n_slots=2).run(
            [make_spec(f"s{s}", s, base) for s in (0, 1)]):
        det = res.detections > 0
        assert det[150:].any()
        # planning exactly in a detection's episode (after it) and in the one after
        after = np.zeros_like(det)
        after[1:] = det[:-1] & ~det[1:]
        assert np.all((res.plan_updates > 0) <= (det | after))
        assert np.array_equal(res.plan_updates[after], 2 * res.steps[after])
        assert res.plan_updates[det].sum() <= 2 * res.steps[det].sum()


def test_new_detector_fields_keep_old_config_hashes() -> None:
    from dynrl_cli.config import RunConfig, config_hash

    old = config_hash(RunConfig(), "x")
    assert old == config_hash(RunConfig.model_validate(
        {"detector": {"rate": 0.01, "model": {"min_count": 50, "threshold": 4.0}}}), "x")
    assert old != config_hash(RunConfig.model_validate({"detector": {"rate": 0.02}}), "x")
    assert old != config_hash(RunConfig.model_validate({"detector": {"model": {"rare": 0.1}}}), "x")


@pytest.mark.parametrize("name", ["frontier", "static", "tune", "tune_static", "claim",
                                  "claim_static", "rest", "rest_static"])
def test_trigger_study_sweeps_validate(name: str) -> None:
    from dynrl_cli.experiment.sweep import load_sweep

    path = PAPER_LAYOUT.parents[1] / "react" / "triggers" / f"{name}.yaml"
    runs = load_sweep(path).runs()
    seeds = {r.spec.seed for r in runs}
    assert seeds == (set(range(20)) if name.startswith("tune") else set(range(20, 40)))
    static = "static" in name
    assert {r.spec.change.kind == "none" for r in runs} == {static}
    # every random trigger's rate is one of the rows' own
    rates = {r.spec.detector.rate for r in runs if r.spec.detector_name == "random"}
    assert all(0 < x < 0.05 for x in rates) and (rates or name == "rest_static")

"""The lockstep engine: determinism across batches and orders, and a room with a known answer."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
from conftest import PAPER_LAYOUT

from dynrl_cli.experiment.engine import Engine, RunResult, WorldSpec
from dynrl_cli.experiment.spec import RunSpec, make_spec
from dynrl_cli.world.layout import load_layout

LAYOUT = load_layout(PAPER_LAYOUT)


def _spec(seed: int, method: str = "PD", settings: dict | None = None,
          snapshot_episodes: tuple[int, ...] = (1, 5, 7)) -> RunSpec:
    args: dict = {"episodes": 8, "change.start_episode": 2, "change.duration_episodes": 3,
                  "max_steps": 4000, **(settings or {}), "agent.method": method}
    return make_spec(f"{method}-{seed}-{sorted((settings or {}).items())}", seed, args,
                     snapshot_episodes)


def _run(specs: list[RunSpec], n_slots: int) -> dict[str, RunResult]:
    eng = Engine(WorldSpec(LAYOUT), n_slots=n_slots)
    return {r.spec.key: r for r in eng.run(specs)}


def _same(a: RunResult, b: RunResult) -> bool:
    return (np.array_equal(a.steps, b.steps) and np.array_equal(a.detections, b.detections)
            and np.array_equal(a.truncated, b.truncated) and np.array_equal(a.wall_end_x, b.wall_end_x)
            and np.array_equal(a.entropy, b.entropy, equal_nan=True)
            and np.array_equal(a.snapshot_q, b.snapshot_q))


def test_runs_identical_alone_in_a_batch_and_in_another_order() -> None:
    probe = [_spec(0), _spec(1, "QL"), _spec(2, settings={"agent.tau": 0.2})]
    others = [_spec(s, m) for s in range(3, 17) for m in ("QL", "PD")][:28]
    alone = {k: v for s in probe for k, v in _run([s], 1).items()}
    batch = _run(probe + others, 31)
    reordered = _run(list(reversed(others)) + probe[::-1], 7)  # small batch: slots get refilled
    for s in probe:
        assert _same(alone[s.key], batch[s.key]), s.key
        assert _same(alone[s.key], reordered[s.key]), s.key


def test_records_are_consistent() -> None:
    res = _run([_spec(5)], 1)[_spec(5).key]
    assert res.steps.shape == (8,) and (res.steps >= 15).all()  # >= 375 mm / 25 mm
    assert np.array_equal(res.truncated, res.steps == 4000)  # cut exactly at the step cap
    # the wall: initial until t_ES = 2, one new length per episode, final from t_EE = 5
    assert res.wall_end_x.tolist() == [350.0, 350.0, 350.0, 400.0, 450.0, 500.0, 500.0, 500.0]
    assert ((res.entropy > 0) & (res.entropy <= 1)).all()
    assert res.snapshot_q.shape == (3, 400, 8)
    # Q-values only move from their initial 5.0 by learning; rewards are 10 at most
    assert res.snapshot_q.max() <= 10.0 + 1e-9


def test_step_cap_truncates() -> None:
    spec = _spec(0, settings={"episodes": 3, "max_steps": 5})
    res = _run([spec], 1)[spec.key]
    assert res.steps.tolist() == [5, 5, 5]
    assert res.truncated.all()


def test_pd_is_ql_until_its_first_detection() -> None:
    # QL and PD share seeds and streams: a PD whose detector never fires is QL record for
    # record, and the paper's PD follows QL episode for episode until its first detection
    ql = _spec(4, "QL")
    pd = _spec(4, "PD", settings={"detector.sample": "all", "detector.theta_m": 0.0})
    mute = _spec(4, "PD", settings={"detector.theta_m": 1e9})
    r = _run([ql, pd, mute], 3)
    assert r[mute.key].detections.sum() == 0
    assert _same(r[mute.key], r[ql.key])
    first = int(np.flatnonzero(r[pd.key].detections)[0])  # IndexError: PD never detected
    assert np.array_equal(r[ql.key].steps[:first], r[pd.key].steps[:first])
    assert not _same(r[pd.key], r[ql.key])


def test_corridor_known_answer(corridor_layout: Path) -> None:
    # 300 x 60 mm corridor, start x = 30, goal x >= 255, no heading noise: no episode can
    # be shorter than 9 moves (30 + 9 * 25 = 255); learning settles within two moves of it
    # (a diagonal move slides along the wall, 17.7 mm forward, and also reaches the next
    # cell, so runs settle on 9, 10 or 11: seeds 2, 0 and 3 here), and some run finds the
    # optimum.
    lay = load_layout(corridor_layout)
    eng = Engine(WorldSpec(lay), n_slots=4)
    specs = [make_spec(str(s), s, {"episodes": 300, "world.heading_noise_rad": 0.0,
                                   "change.kind": "none", "agent.method": "QL", "max_steps": 5000})
             for s in range(4)]
    res = list(eng.run(specs))
    for r in res:
        assert (r.steps >= 9).all()
        assert r.steps[:5].mean() > 5 * r.steps[-50:].mean()
        assert r.steps[-50:].mean() <= 11
    assert any((r.steps[-50:] == 9).all() for r in res)


def test_policy_cache_matches_q_table_bit_for_bit() -> None:
    # The kernel caches each state's Boltzmann weights and entropy between visits. Every
    # row it holds as current must be exactly what the reference functions compute from
    # the Q-table now: a stale row (a Q write that forgot to clear it) would fail here.
    from dynrl_cli.agents.qlearning import policy_entropy
    from dynrl_cli.experiment import kernel as K

    specs = [_spec(0, settings={"episodes": 30, "change.start_episode": 10,
                                "change.duration_episodes": 5}, snapshot_episodes=()),
             _spec(1, settings={"episodes": 30, "change.start_episode": 10,
                                "change.duration_episodes": 5,
                                "detector.reset_target": "state_and_incoming", "detector.sample": "all",
                                "detector.theta_m": 0.0}, snapshot_episodes=())]
    eng = Engine(WorldSpec(LAYOUT), n_slots=2)
    done = list(eng.run(specs))  # each slot keeps its run's final tables
    assert len(done) == 2 and done[1].detections.sum() > 0
    checked = 0
    for b in range(2):
        n = eng.Q.shape[2]
        tau = eng.pf[b, K.PF_TAU]
        for s in np.flatnonzero(eng.pol_ok[b]):
            q = eng.Q[b, s]
            w = np.array([math.exp((v - q.max()) / tau) for v in q])  # libm, as the kernel
            assert np.array_equal(eng.pol[b, s, :n], w)
            assert eng.pol[b, s, n + K.POL_Z] == sum(w.tolist())
            h = eng.pol[b, s, n + K.POL_H]
            if h == h:
                assert h == policy_entropy(q.copy(), tau)
            checked += 1
    assert checked > 100


def test_the_engine_equals_the_reference_loop_on_pymunks_python_api() -> None:
    # The engine calls Pymunk's queries from compiled code (and skips them for free moves);
    # the benchmark's reference loop makes every move through Pymunk's Python API. The
    # runs must be the same, episode by episode, while the wall moves; progress flows
    # during the run and adds up to the steps taken.
    from dynrl_cli.bench import reference_run

    specs = [_spec(s, m, settings={"episodes": 12, "change.start_episode": 3,
                                   "change.duration_episodes": 4}) for s in range(5)
             for m in ("QL", "PD")]
    eng = Engine(WorldSpec(LAYOUT), n_slots=4)
    calls: list[int] = []
    res = {r.spec.key: r for r in eng.run(specs, on_progress=lambda s, e, r: calls.append(s),
                                          progress_every_s=0.0)}
    assert sum(calls) == sum(int(r.steps.sum()) for r in res.values())
    assert len(calls) > 3
    for spec in specs:
        assert np.array_equal(reference_run(WorldSpec(LAYOUT), spec), res[spec.key].steps), spec.key


def test_a_run_built_by_hand_is_the_default_config_run() -> None:
    # make_spec serves code that builds a run by hand (tests, dynrl bench): with no
    # settings it must compute what the default config computes, or a benchmark would
    # measure another run; recording (snapshots) is the runner's choice, not a run's
    from dynrl_cli.config import RunConfig
    from dynrl_cli.experiment.spec import identity, spec_for

    from_config = spec_for(RunConfig(), 0, "k")
    by_hand = make_spec("k", 0)
    assert from_config.snapshot_episodes and not by_hand.snapshot_episodes
    assert identity(dataclasses.replace(from_config, snapshot_episodes=())) == identity(by_hand)
    assert identity(from_config) != identity(by_hand)
    assert identity(by_hand.with_settings({"agent.tau": 0.2})) != identity(by_hand)


# every detector setting (the config's detector section), each set away from its default
_DETECTOR_ALT: dict[str, list[object]] = {
    "theta_t": [3], "theta_m": [0.05], "ema_short": [5], "ema_long": [40], "signal": [4],
    "signal_kind": ["ema"], "feed": ["mean"], "reset_history": [True],
    "kind": ["page_hinkley", "adwin", "oracle", "periodic"], "sample": ["all"],
    "reset_target": ["state_and_incoming"], "period_episodes": [2],
    "page_hinkley.min_instances": [5], "page_hinkley.delta": [0.1],
    "page_hinkley.threshold": [0.2], "page_hinkley.alpha": [0.9], "page_hinkley.mode": ["both"],
    "adwin.delta": [0.1], "adwin.clock": [4], "adwin.min_window_length": [2],
    "adwin.grace_period": [3], "adwin.direction": ["both"], "oracle_at": ["end"],
    "entropy": ["bits"]}


def _leaves(d: dict, prefix: str = "") -> list[str]:
    return [k for n, v in d.items()
            for k in (_leaves(v, f"{prefix}{n}.") if isinstance(v, dict) else [prefix + n])]


def test_ql_records_ignore_every_detector_setting() -> None:
    # what lets a sweep compute a QL run once for all detector settings (spec.identity)
    from dynrl_cli.config import DetectorConfig
    from dynrl_cli.experiment.spec import identity

    assert sorted(_DETECTOR_ALT) == sorted(_leaves(DetectorConfig().model_dump()))
    base = _spec(0, "QL", settings={"episodes": 6, "change.start_episode": 2,
                                    "change.duration_episodes": 2})
    specs = [base] + [base.with_settings({f"detector.{f}": v}, key=f"{f}={v}")
                      for f, vs in _DETECTOR_ALT.items() for v in vs]
    assert len({identity(s) for s in specs}) == 1
    res = _run(specs, 31)
    for s in specs[1:]:
        assert _same(res[s.key], res[base.key]), s.key
    # while for PD they are settings that matter
    pd_spec = base.with_settings({"agent.method": "PD"})
    assert identity(pd_spec.with_settings({"detector.theta_m": 0.05})) != identity(pd_spec)


def test_lean_and_full_kernels_give_the_same_records() -> None:
    """A run without Page-Hinkley, ADWIN or a reaction gives the same records in the lean
    kernel (alone) and in the full one (batched with an ADWIN run, which needs it); every
    detector kind that runs lean is checked (none, MACD, the oracle, periodic resets)."""
    from dynrl_cli.experiment.engine import needs_full

    lean_runs = [_spec(0), _spec(1, "QL"), _spec(2, settings={"detector.kind": "oracle"}),
                 _spec(3, settings={"detector.kind": "periodic", "detector.period_episodes": 3})]
    adwin = _spec(4, settings={"detector.kind": "adwin"})
    assert not needs_full(lean_runs) and needs_full([adwin])
    assert needs_full([_spec(5, settings={"reaction.reset": "zero"})])
    eng = Engine(WorldSpec(LAYOUT), n_slots=5)
    lean = {r.spec.key: r for r in eng.run(lean_runs)}
    assert eng._full is None
    full = {r.spec.key: r for r in eng.run([adwin, *lean_runs])}
    assert eng._full is not None
    for s in lean_runs:
        assert _same(lean[s.key], full[s.key]), s.key


def test_a_run_that_needs_the_full_kernel_is_refused_in_a_lean_batch() -> None:
    import pytest

    eng = Engine(WorldSpec(LAYOUT), n_slots=1, max_episodes=8, max_snapshots=3)
    eng._full = None
    with pytest.raises(RuntimeError, match="full kernel"):
        eng._load(0, _spec(6, settings={"detector.kind": "page_hinkley"}))

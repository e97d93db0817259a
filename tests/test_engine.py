"""The lockstep engine: determinism across batches and orders, and a room with a known answer."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
from conftest import PAPER_LAYOUT

from dynrl_cli.experiment.engine import Engine, RunResult, RunSpec, WorldSpec
from dynrl_cli.world.layout import load_layout

LAYOUT = load_layout(PAPER_LAYOUT)


def _spec(seed: int, method: str = "PD", **kw: object) -> RunSpec:
    args: dict = {"episodes": 8, "change_start": 2, "change_duration": 3, "max_steps": 4000,
                  "snapshot_episodes": (1, 5, 7)}
    args.update(kw)
    return RunSpec(key=f"{method}-{seed}-{sorted(kw.items())}", seed=seed, method=method, **args)


def _run(specs: list[RunSpec], n_slots: int) -> dict[str, RunResult]:
    eng = Engine(WorldSpec(LAYOUT), n_slots=n_slots)
    return {r.spec.key: r for r in eng.run(specs)}


def _same(a: RunResult, b: RunResult) -> bool:
    return (np.array_equal(a.steps, b.steps) and np.array_equal(a.detections, b.detections)
            and np.array_equal(a.truncated, b.truncated) and np.array_equal(a.wall_end_x, b.wall_end_x)
            and np.array_equal(a.entropy, b.entropy, equal_nan=True)
            and np.array_equal(a.snapshot_q, b.snapshot_q))


def test_runs_identical_alone_in_a_batch_and_in_another_order() -> None:
    probe = [_spec(0), _spec(1, "QL"), _spec(2, tau=0.2)]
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
    res = _run([_spec(0, episodes=3, max_steps=5)], 1)[_spec(0, episodes=3, max_steps=5).key]
    assert res.steps.tolist() == [5, 5, 5]
    assert res.truncated.all()


def test_same_seed_same_episodes_for_ql_and_pd_until_the_first_detection() -> None:
    # QL and PD share seeds; until PD's first detection they behave identically. The
    # detector needs its long MACD window before it can fire, so with this seed the first
    # episodes hold no detection: the comparison below is never empty.
    ql_s, pd_s = _spec(4, "QL", episodes=4), _spec(4, "PD", episodes=4)
    r = _run([ql_s, pd_s], 2)
    ql, pd = r[ql_s.key], r[pd_s.key]
    fired = np.flatnonzero(pd.detections > 0)
    first = int(fired[0]) if len(fired) else len(pd.detections)
    assert first >= 2, pd.detections.tolist()
    assert ql.steps[:first].tolist() == pd.steps[:first].tolist()
    assert np.array_equal(ql.entropy[:first], pd.entropy[:first])
    assert ql.detections.sum() == 0  # QL has no detector


def test_corridor_known_answer(corridor_layout: Path) -> None:
    # 300 x 60 mm corridor, start x = 30, goal x >= 255, no heading noise: no episode can
    # be shorter than 9 moves (30 + 9 * 25 = 255); learning settles within two moves of it
    # (a diagonal move slides along the wall, 17.7 mm forward, and also reaches the next
    # cell, so runs settle on 9, 10 or 11: seeds 2, 0 and 3 here), and some run finds the
    # optimum.
    lay = load_layout(corridor_layout)
    eng = Engine(WorldSpec(lay), n_slots=4)
    specs = [RunSpec(key=str(s), seed=s, episodes=300, heading_noise_rad=0.0, change_kind="none",
                     method="QL", max_steps=5000) for s in range(4)]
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

    specs = [_spec(0, episodes=30, change_start=10, change_duration=5, snapshot_episodes=()),
             _spec(1, episodes=30, change_start=10, change_duration=5, snapshot_episodes=(),
                   reset_target="state_and_incoming", sample="all", theta_m=0.0)]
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


def test_compiled_pymunk_rounds_equal_python_rounds() -> None:
    # The engine calls Chipmunk from its compiled loop; driving the rounds from Python
    # through pymunk's public API must give the same runs, including while the wall
    # moves (rounds that return to Python to move it) and when the compiled loop stops
    # after a few rounds to report progress.
    specs = [_spec(s, m, episodes=12, change_start=3, change_duration=4) for s in range(6)
             for m in ("QL", "PD")]
    results = {}
    for native, rounds in ((False, 0), (True, 2000), (True, 3)):
        eng = Engine(WorldSpec(LAYOUT), n_slots=5)
        eng.native, eng.native_rounds = native, rounds
        eng.physics.fast = native  # the Python-driven rounds take the public pymunk API
        calls: list[int] = []

        def progress(steps: int, episodes: int, runs: int, calls: list[int] = calls) -> None:
            calls.append(steps)

        results[(native, rounds)] = {r.spec.key: r for r in eng.run(
            specs, on_progress=progress, progress_every_s=0.0)}
        assert sum(calls) == sum(int(r.steps.sum()) for r in results[(native, rounds)].values())
        assert len(calls) > 10  # progress flows during the run, not only at its end
    ref = results[(False, 0)]
    for key in ((True, 2000), (True, 3)):
        assert results[key].keys() == ref.keys()
        for k, r in ref.items():
            assert _same(results[key][k], r), (key, k)


def test_runspec_defaults_are_the_config_defaults() -> None:
    # RunSpec's defaults serve code that builds a run by hand (tests, dynrl bench); they
    # must say what the config schema says, or a benchmark would measure another run
    import dataclasses

    from dynrl_cli.config import RunConfig
    from dynrl_cli.experiment.runner import spec_for

    from_config = spec_for(RunConfig(), 0, "k")
    by_hand = RunSpec(key="k", seed=0)
    differ = [f.name for f in dataclasses.fields(RunSpec)
              if getattr(from_config, f.name) != getattr(by_hand, f.name)]
    assert differ == ["snapshot_episodes"]  # recording is the runner's choice, not a run's


# every detector setting, each set away from its default
_DETECTOR_ALT: dict[str, list[object]] = {
    "theta_t": [3], "theta_m": [0.05], "ema_short": [5], "ema_long": [10], "signal": [4],
    "signal_kind": ["ema"], "feed": ["mean"], "reset_history": [True],
    "detector_kind": ["page_hinkley", "adwin", "oracle", "periodic"], "sample": ["all"],
    "reset_target": ["state_and_incoming"], "period": [2], "ph_min_instances": [5],
    "ph_delta": [0.1], "ph_threshold": [0.2], "ph_alpha": [0.9], "ph_mode": ["both"],
    "adwin_delta": [0.1], "adwin_clock": [4], "adwin_min_window": [2], "adwin_grace": [3],
    "adwin_direction": ["both"], "oracle_at": ["end"]}


def test_ql_records_ignore_every_detector_setting() -> None:
    # what lets a sweep compute a QL run once for all detector settings (runner.identity)
    from dynrl_cli.experiment.runner import DETECTOR_FIELDS, identity

    assert sorted(_DETECTOR_ALT) == sorted(DETECTOR_FIELDS)
    base = _spec(0, "QL", episodes=6, change_start=2, change_duration=2)
    specs = [base] + [dataclasses.replace(base, key=f"{f}={v}", **{f: v})
                      for f, vs in _DETECTOR_ALT.items() for v in vs]
    assert len({identity(s) for s in specs}) == 1
    res = _run(specs, 31)
    for s in specs[1:]:
        assert _same(res[s.key], res[base.key]), s.key
    # while for PD they are settings that matter
    pd_spec = dataclasses.replace(base, method="PD")
    assert identity(dataclasses.replace(pd_spec, theta_m=0.05)) != identity(pd_spec)

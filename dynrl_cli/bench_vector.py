"""``dynrl bench --vector``: the native vector env against Gymnasium's ``SyncVectorEnv``.

Both step ``num_envs`` copies of the env with the same random actions from the same
seeds (so the same trajectories, the same moves that need Pymunk), one after the other
in this process, each after the same warm-up; the ratio is the native env's speed-up.
Pairs alternate which env goes first, and each rate is measured both in wall-clock and
in CPU time of this process (on a shared machine the CPU time is the steadier one).

Each step of either env makes the same moves: the free-move test, then Pymunk's queries
for the moves that may touch a wall (:func:`~dynrl_cli.world.physics.native_move`); what
differs is the Python around them.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

ENV_ID = "dynrl/DynamicPathPlanning-v0"
WARMUP_STEPS = 50


def _rate(venv: Any, actions: np.ndarray) -> tuple[float, float]:
    """(wall-clock, CPU) agent steps per second of ``venv`` over ``actions``."""
    venv.reset(seed=0)
    for a in actions[:WARMUP_STEPS]:  # warm-up: compiled code loaded, buffers allocated
        venv.step(a)
    venv.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        venv.step(a)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return actions.size / dt, actions.size / max(dc, 1e-9)


def vector_bench(num_envs: int = 31, steps: int = 2000, seed: int = 0,
                 max_steps: int = 20_000, repeat: int = 1) -> dict[str, Any]:
    """Agent steps per second of both vector envs on ``steps`` steps of ``num_envs`` envs,
    measured ``repeat`` times side by side; the median pair's rates and all ratios, in
    wall-clock and in CPU time."""
    import gymnasium as gym

    from dynrl_cli._gymreg import register

    register()  # dynrl_cli may have been imported before gymnasium

    actions = np.random.default_rng(seed).integers(0, 8, size=(steps, num_envs))
    native = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                          max_steps=max_steps)
    sync = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync",
                        max_steps=max_steps)
    pairs = []
    for k in range(repeat):
        if k % 2 == 0:
            rn = _rate(native, actions)
            rs = _rate(sync, actions)
        else:  # every other pair the other way round, so neither always runs first
            rs = _rate(sync, actions)
            rn = _rate(native, actions)
        pairs.append((rn[0] / rs[0], rn[0], rs[0], rn[1] / rs[1], rn[1], rs[1]))
    native.close()
    sync.close()
    ratio, r_native, r_sync = sorted(p[:3] for p in pairs)[(repeat - 1) // 2]
    cpu_ratio, c_native, c_sync = sorted(p[3:] for p in pairs)[(repeat - 1) // 2]
    return {"num_envs": num_envs, "steps": steps, "native_steps_per_s": r_native,
            "sync_steps_per_s": r_sync, "ratio": ratio, "ratios": [p[0] for p in pairs],
            "cpu_native_steps_per_s": c_native, "cpu_sync_steps_per_s": c_sync,
            "cpu_ratio": cpu_ratio, "cpu_ratios": [p[3] for p in pairs],
            "native_us_per_step": num_envs * 1e6 / c_native,
            "sync_us_per_step": num_envs * 1e6 / c_sync}


def print_vector_bench(num_envs: int, repeat: int, json_out: bool) -> None:
    """What ``dynrl bench --vector`` prints."""
    import json

    import typer

    res = vector_bench(num_envs, repeat=repeat)
    if json_out:
        typer.echo(json.dumps(res, indent=2))
        return
    typer.echo(f"workload: {num_envs} envs x {res['steps']} steps, random actions, paper room")
    typer.echo(f"{'':19}{'wall clock':>14}{'CPU time':>14}  (agent steps/s)")
    typer.echo(f"native vector env  {res['native_steps_per_s']:>13,.0f}"
               f"{res['cpu_native_steps_per_s']:>14,.0f}")
    typer.echo(f"SyncVectorEnv      {res['sync_steps_per_s']:>13,.0f}"
               f"{res['cpu_sync_steps_per_s']:>14,.0f}")
    typer.echo(f"ratio              {res['ratio']:>12.1f}x{res['cpu_ratio']:>13.1f}x")
    if repeat > 1:
        typer.echo(f"  pairs, wall clock: {', '.join(f'{r:.1f}' for r in res['ratios'])}; "
                   f"CPU time: {', '.join(f'{r:.1f}' for r in res['cpu_ratios'])} "
                   f"(median quoted)")
    typer.echo(f"CPU time per vector step: native {res['native_us_per_step']:,.0f} us, "
               f"SyncVectorEnv {res['sync_us_per_step']:,.0f} us")

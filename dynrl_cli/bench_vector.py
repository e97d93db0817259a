"""``dynrl bench --vector``: the native vector env against Gymnasium's ``SyncVectorEnv``.

Both step ``num_envs`` copies of the env with the same random actions, one after the
other in this process, after a warm-up; the ratio is the native env's speed-up.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

ENV_ID = "dynrl/DynamicPathPlanning-v0"


def _rate(venv: Any, actions: np.ndarray) -> float:
    venv.reset(seed=0)
    for a in actions[:50]:  # warm-up: compiled code loaded, buffers allocated
        venv.step(a)
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    dt = time.perf_counter() - t0
    return actions.size / dt


def vector_bench(num_envs: int = 31, steps: int = 2000, seed: int = 0,
                 max_steps: int = 20_000, repeat: int = 1) -> dict[str, Any]:
    """Agent steps per second of both vector envs on ``steps`` steps of ``num_envs`` envs,
    measured ``repeat`` times side by side; the median pair's rates and all ratios."""
    import gymnasium as gym

    import dynrl_cli  # noqa: F401  (registers the env)

    actions = np.random.default_rng(seed).integers(0, 8, size=(steps, num_envs))
    native = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                          max_steps=max_steps)
    sync = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync",
                        max_steps=max_steps)
    pairs = []
    for _ in range(repeat):
        r_native = _rate(native, actions)
        r_sync = _rate(sync, actions)
        pairs.append((r_native / r_sync, r_native, r_sync))
    native.close()
    sync.close()
    ratio, r_native, r_sync = sorted(pairs)[(repeat - 1) // 2]
    return {"num_envs": num_envs, "steps": steps, "native_steps_per_s": r_native,
            "sync_steps_per_s": r_sync, "ratio": ratio, "ratios": [p[0] for p in pairs]}


def print_vector_bench(num_envs: int, repeat: int, json_out: bool) -> None:
    """What ``dynrl bench --vector`` prints."""
    import json

    import typer

    res = vector_bench(num_envs, repeat=repeat)
    if json_out:
        typer.echo(json.dumps(res, indent=2))
        return
    typer.echo(f"workload: {num_envs} envs x {res['steps']} steps, random actions, paper room")
    typer.echo(f"native vector env  {res['native_steps_per_s']:>10,.0f} agent steps/s")
    typer.echo(f"SyncVectorEnv      {res['sync_steps_per_s']:>10,.0f} agent steps/s")
    typer.echo(f"ratio              {res['ratio']:>10.1f} x" + (
        f"  (median of {repeat} pairs: {', '.join(f'{r:.1f}' for r in res['ratios'])})"
        if repeat > 1 else ""))

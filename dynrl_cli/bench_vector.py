"""``dynrl bench --vector``: the native vector env against Gymnasium's ``SyncVectorEnv``.

Both step ``num_envs`` copies of the env with the same random actions from the same
seeds (so the same trajectories, the same moves that need Pymunk), one after the other
in this process, each after the same warm-up; the ratio is the native env's speed-up.
Pairs alternate which env goes first, and each rate is measured both in wall-clock and
in CPU time of this process (on a shared machine the CPU time is the steadier one).

Last, ``repeat`` more passes of each measure what bounds the ratio: the CPU time of the Pymunk moves
(:func:`~dynrl_cli.world.physics.native_round`) inside each env. Both make the same
Pymunk calls for the same moves, so ``SyncVectorEnv``'s time per step divided by the
native env's Pymunk time per step is the highest ratio the native env could reach if
everything else it does cost nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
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


@contextmanager
def _timed_native_rounds(acc: list[float]) -> Iterator[None]:
    """Make the native env's step time its Pymunk moves into ``acc`` = [CPU s, moves].

    Swaps :func:`~dynrl_cli.vector_env._step_all` for the same three compiled pieces
    called one by one (``_moves``, ``_rounds``, ``_outcome``), which give the same
    trajectory; it reports both episode-end and noise flags, so ``step`` checks both
    every step, as its slow path does."""
    from dynrl_cli import vector_env as V

    def step_all(g: Any, segs: Any, walls: Any, goals: Any, pos: Any, actions: Any,
                 moving: Any, noise: Any, cursor: Any, sigma: float, step_len: float,
                 n_sub: int, max_steps: int, disp: Any, blocked: Any, steps: Any,
                 terminated: Any, truncated: Any, rewards: Any, state: Any, h: Any,
                 mem: Any) -> int:
        if actions.min() < 0 or actions.max() > 7:
            return V.BAD_ACTION
        k = V._moves(g, segs, walls, pos, actions, moving, noise, cursor, sigma, step_len,
                     n_sub, disp, blocked)
        if k:
            c0 = time.process_time()
            ok = V._rounds(blocked, pos, disp, n_sub, h, mem)
            acc[0] += time.process_time() - c0
            acc[1] += k
            if not ok:
                return V.BUFFER_MOVED
        V._outcome(g, pos, goals, moving, steps, max_steps, terminated, truncated, rewards,
                   state)
        return V.ANY_DONE | V.NEED_NOISE

    orig = V._step_all
    setattr(V, "_step_all", step_all)  # noqa: B010  (a measurement swap; mypy sees a Dispatcher)
    try:
        yield
    finally:
        setattr(V, "_step_all", orig)  # noqa: B010


@contextmanager
def _timed_sync_rounds(acc: list[float]) -> Iterator[None]:
    """Make every single env's Pymunk move time itself into ``acc`` = [CPU s, moves]."""
    from dynrl_cli.world import physics as P

    orig = P.native_round

    def rnd(*args: Any) -> bool:
        c0 = time.process_time()
        ok: bool = orig(*args)
        acc[0] += time.process_time() - c0
        acc[1] += 1
        return ok

    setattr(P, "native_round", rnd)  # noqa: B010  (as above)
    try:
        yield
    finally:
        setattr(P, "native_round", orig)  # noqa: B010


def _pymunk_share(venv: Any, actions: np.ndarray,
                  timer: Callable[[list[float]], Any]) -> tuple[float, float, int]:
    """(CPU s of the whole run, CPU s of its Pymunk moves, number of Pymunk moves)."""
    acc = [0.0, 0.0]
    venv.reset(seed=0)
    with timer(acc):
        for a in actions[:WARMUP_STEPS]:
            venv.step(a)
        acc[0] = acc[1] = 0.0
        venv.reset(seed=0)
        c0 = time.process_time()
        for a in actions:
            venv.step(a)
        total = time.process_time() - c0
    return total, acc[0], int(acc[1])


def vector_bench(num_envs: int = 31, steps: int = 2000, seed: int = 0,
                 max_steps: int = 20_000, repeat: int = 1) -> dict[str, Any]:
    """Agent steps per second of both vector envs on ``steps`` steps of ``num_envs`` envs,
    measured ``repeat`` times side by side; the median pair's rates and all ratios, in
    wall-clock and in CPU time, and the Pymunk share that bounds the ratio."""
    import gymnasium as gym

    import dynrl_cli  # noqa: F401  (registers the env)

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
    shares = [(*_pymunk_share(native, actions, _timed_native_rounds),
               *_pymunk_share(sync, actions, _timed_sync_rounds)) for _ in range(repeat)]
    native.close()
    sync.close()
    ratio, r_native, r_sync = sorted(p[:3] for p in pairs)[(repeat - 1) // 2]
    cpu_ratio, c_native, c_sync = sorted(p[3:] for p in pairs)[(repeat - 1) // 2]
    us = 1e6 / steps  # CPU seconds of the run -> microseconds per vector step

    def med(j: int) -> float:
        return float(np.median([sh[j] for sh in shares])) * us

    sync_us = num_envs * 1e6 / c_sync  # the median pair's SyncVectorEnv
    return {"num_envs": num_envs, "steps": steps, "native_steps_per_s": r_native,
            "sync_steps_per_s": r_sync, "ratio": ratio, "ratios": [p[0] for p in pairs],
            "cpu_native_steps_per_s": c_native, "cpu_sync_steps_per_s": c_sync,
            "cpu_ratio": cpu_ratio, "cpu_ratios": [p[3] for p in pairs],
            "pymunk_moves": shares[0][2], "pymunk_fraction": shares[0][2] / actions.size,
            "sync_pymunk_moves": shares[0][5],
            "native_us_per_step": num_envs * 1e6 / c_native, "sync_us_per_step": sync_us,
            "native_pymunk_us_per_step": med(1), "sync_pymunk_us_per_step": med(4),
            # per timed pass: SyncVectorEnv's whole step over the native env's Pymunk
            # moves, measured back to back (a load change between passes cancels less)
            "bound": float(np.median([sh[3] / max(sh[1], 1e-12) for sh in shares])),
            "bounds": [sh[3] / max(sh[1], 1e-12) for sh in shares]}


def print_vector_bench(num_envs: int, repeat: int, json_out: bool) -> None:
    """What ``dynrl bench --vector`` prints."""
    import json

    import typer

    res = vector_bench(num_envs, repeat=repeat)
    if json_out:
        typer.echo(json.dumps(res, indent=2))
        return
    typer.echo(f"workload: {num_envs} envs x {res['steps']} steps, random actions, paper room; "
               f"{res['pymunk_fraction']:.1%} of the moves need Pymunk")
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
               f"SyncVectorEnv {res['sync_us_per_step']:,.0f} us; their Pymunk moves "
               f"{res['native_pymunk_us_per_step']:,.0f} us and "
               f"{res['sync_pymunk_us_per_step']:,.0f} us (median of {repeat} timed passes)")
    typer.echo(f"bound: with nothing but its Pymunk moves the native env would be at most "
               f"{res['bound']:.1f}x SyncVectorEnv (each timed pass's SyncVectorEnv step over "
               f"the native env's Pymunk time: {', '.join(f'{b:.1f}' for b in res['bounds'])})")

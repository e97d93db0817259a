"""Compile the engine once, before any run starts, and say so while it happens.

Numba compiles the kernel the first time it is called, and keeps the machine code in
its on-disk cache (one folder per version of the sources, see :mod:`dynrl_cli._jitcache`).
Without care, that first call happens inside the first run: its ``wall_time_s`` then
counts the compiling, the progress bar sits at 0 with no word why, and every worker
process of a sweep compiles the same code at the same time. So:

- :func:`warm_up` calls every compiled function a run uses once, on a tiny run (a
  cache load when the cache is warm, about a second), before the runs start;
- :func:`ensure_compiled` is the parent's version: it compiles only when the cache has
  no entry yet, printing one line while it does, so that worker processes find the
  cache warm and only load it;
- :class:`~dynrl_cli.experiment.dask_warmup.WarmUpPlugin` does the same on each Dask
  worker before it takes tasks;
- ``dynrl compile`` (and ``make setup``) runs :func:`warm_up` on its own.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

Say = Callable[[str], None]

_WARM = False  # set once this process has called every compiled function


def to_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cached() -> bool:
    """Whether numba's cache holds the kernel for this version of the sources (the
    compiled functions would load, not compile). False when it cannot tell."""
    from dynrl_cli.experiment import kernel

    try:
        disp: Any = kernel.run_rounds
        index = disp._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba internals: when in doubt, compile
        return False
    return bool(index)


def warm_up(geometry: bool = False) -> float:
    """Call every compiled function a run uses on a tiny run of the paper room (compiling
    them, or loading them from the cache); with ``geometry`` also the shortest-path and
    ground-truth functions (layout checks, the oracle). Returns the seconds it took."""
    global _WARM
    t0 = time.perf_counter()
    from dynrl_cli.experiment.engine import Engine, WorldSpec
    from dynrl_cli.experiment.spec import make_spec
    from dynrl_cli.world.layout import DEFAULT_LAYOUT, load_layout

    layout = load_layout(DEFAULT_LAYOUT)
    if geometry:
        from dynrl_cli.world.groundtruth import affected_states
        from dynrl_cli.world.validate import validate_layout

        validate_layout(layout, 25.0)
        affected_states(layout)
    if not _WARM:
        eng = Engine(WorldSpec(layout), n_slots=1, max_episodes=2, max_snapshots=1)
        spec = make_spec("warm-up", 0, {"episodes": 2, "max_steps": 50,
                                        "change.start_episode": 0,
                                        "change.duration_episodes": 1}, snapshot_episodes=(0,))
        for _ in eng.run([spec]):
            pass
        _WARM = True
    return time.perf_counter() - t0


def ensure_compiled(say: Say | None = to_stderr) -> float:
    """Compile the engine in this process unless numba's cache already holds it; print a
    line (through ``say``) while compiling. Returns the seconds spent (0 when cached)."""
    if _WARM or cached():
        return 0.0
    if say is not None:
        say("compiling the engine (once per machine and dynrl version; about 25 s of CPU) ...")
    dt = warm_up()
    if say is not None:
        say(f"compiled in {dt:.0f} s")
    return dt

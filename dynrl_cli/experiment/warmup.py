"""Compile the engine once, before any run starts, and say so while it happens.

Numba compiles the kernel the first time it is called, and keeps the machine code in
its on-disk cache (one folder per version of the sources, see :mod:`dynrl_cli._jitcache`).
Without care, that first call happens inside the first run: its ``wall_time_s`` then
counts the compiling, the progress bar sits at 0 with no word why, and every worker
process of a sweep compiles the same code at the same time. So:

- :func:`warm_up` calls every compiled function a run uses once, on a tiny run (a
  cache load when the cache is warm, about a second), before the runs start, for each
  variant of the kernel the runs need (the lean one for runs without Page-Hinkley, ADWIN
  or a reaction, the full one for those: :data:`dynrl_cli.experiment.kernel.Full`);
- :func:`ensure_compiled` is the parent's version: it compiles only when the cache has
  no entry yet, printing one line while it does, so that worker processes find the
  cache warm and only load it;
- :class:`~dynrl_cli.experiment.dask_warmup.WarmUpPlugin` does the same on each Dask
  worker before it takes tasks;
- ``dynrl compile`` (and ``make setup``) runs :func:`warm_up` on its own, for both.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

Say = Callable[[str], None]

#: The kernel's two variants (:data:`dynrl_cli.experiment.kernel.Full`): ``False`` the
#: lean kernel (every run without Page-Hinkley, ADWIN or a reaction), ``True`` the full one.
LEAN, FULL = False, True
BOTH = (LEAN, FULL)

_COMPILE_S = {LEAN: 15, FULL: 25}  # CPU seconds of a cold compile here, for the message
_WARM: set[bool] = set()  # the variants this process has called every function of


def to_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def variants(specs: Iterable[Any]) -> tuple[bool, ...]:
    """The variants the runs ``specs`` (RunSpecs) can need: the full kernel if any needs
    it, the lean one if any can do without (a batch of those runs lean)."""
    from dynrl_cli.experiment.engine import needs_full

    need = {needs_full([s]) for s in specs}
    return tuple(v for v in BOTH if v in need)


def cached(full: bool = LEAN) -> bool:
    """Whether numba's cache holds that variant of the kernel for this version of the
    sources (its functions would load, not compile). False when it cannot tell."""
    from numba.core import types

    from dynrl_cli.experiment import kernel

    try:
        disp: Any = kernel.advance
        index = disp._cache._cache_file._load_index()
        sigs = [key[0] for key in index]
        return any(isinstance(sig[-1], types.NoneType) != full for sig in sigs)
    except Exception:  # noqa: BLE001 - numba internals: when in doubt, compile
        return False


def warm_up(geometry: bool = False, full: Iterable[bool] = (LEAN,)) -> float:
    """Call every compiled function a run uses on a tiny run of the paper room (compiling
    them, or loading them from the cache), once per variant in ``full``; with
    ``geometry`` also the shortest-path and ground-truth functions (layout checks, the
    oracle). Returns the seconds it took."""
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
    for variant in full:
        if variant in _WARM:
            continue
        eng = Engine(WorldSpec(layout), n_slots=1, max_episodes=2, max_snapshots=1)
        # ADWIN needs the full kernel, and running it compiles all of that kernel
        extra = {"detector.kind": "adwin"} if variant else {}
        spec = make_spec("warm-up", 0, {"episodes": 2, "max_steps": 50,
                                        "change.start_episode": 0,
                                        "change.duration_episodes": 1, **extra},
                         snapshot_episodes=(0,))
        for _ in eng.run([spec]):
            pass
        _WARM.add(variant)
    return time.perf_counter() - t0


def names(variants: Iterable[bool]) -> str:
    """``"lean"``, ``"full"`` or ``"lean and full"``."""
    return " and ".join("full" if v else "lean" for v in variants)


def announce(todo: list[bool], say: Say | None) -> None:
    """Say, through ``say``, that the kernels ``todo`` are being compiled and how long
    that takes."""
    if say is not None and todo:
        kernels = "kernels" if len(todo) > 1 else "kernel"
        cpu = sum(_COMPILE_S[v] for v in todo)
        say(f"compiling the engine ({names(todo)} {kernels}; once per machine and dynrl "
            f"version; about {cpu} s of CPU) ...")


def ensure_compiled(say: Say | None = to_stderr, full: Iterable[bool] = (LEAN,)) -> float:
    """Compile the engine's variants ``full`` in this process unless numba's cache already
    holds them; print a line (through ``say``) while compiling. Returns the seconds spent
    (0 when cached)."""
    todo = [v for v in full if v not in _WARM and not cached(v)]
    if not todo:
        return 0.0
    announce(todo, say)
    dt = warm_up(full=todo)
    if say is not None:
        say(f"compiled in {dt:.0f} s")
    return dt

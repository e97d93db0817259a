"""``dynrl compile``: compile the engine now, into numba's cache, so later commands start fast.

Registered on the app in :mod:`dynrl_cli.cli`.
"""

from __future__ import annotations

import typer


def compile_() -> None:
    """Compile the engine's numba code into the cache (once per machine and dynrl version).

    Every command compiles what it needs on first use anyway (and says so); this does it
    up front, for instance right after installing, so that the first run, each worker of
    the first sweep and the test suite start warm. With a warm cache it only loads the
    code and prints how long that took. `make setup` runs it.

    Example:

        dynrl compile
    """
    import os
    import time

    from dynrl_cli.experiment import warmup

    t0 = time.perf_counter()
    todo = [v for v in warmup.BOTH if not warmup.cached(v)]
    was = not todo
    warmup.announce(todo, lambda msg: typer.echo(msg, err=True))
    warmup.warm_up(geometry=True, full=warmup.BOTH)
    dt = time.perf_counter() - t0
    where = os.environ.get("NUMBA_CACHE_DIR", "numba's default cache")
    typer.echo(f"{'loaded' if was else 'compiled'} in {dt:.1f} s; cache: {where}")

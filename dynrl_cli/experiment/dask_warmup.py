"""The Dask worker plugin that compiles the engine on each worker before it takes tasks.

Its own module because it subclasses Dask's ``WorkerPlugin``: only ``dynrl sweep
--scheduler`` imports it, and Dask is an optional dependency.
"""

from __future__ import annotations

import logging
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from dynrl_cli.experiment import warmup


class WarmUpPlugin(WorkerPlugin):
    """Each worker compiles (or loads from its cache) the engine when the plugin is
    registered or the worker joins, and logs a line before and after. Registering it
    returns once every current worker is warm, so the sweep's bar starts moving with the
    first results instead of sitting at 0 while each worker compiles unseen."""

    name = "dynrl-warm-up"

    def __init__(self, full: tuple[bool, ...] = warmup.BOTH) -> None:
        self.full = tuple(full)  # the kernels to compile (warmup.LEAN, warmup.FULL)

    async def setup(self, worker: Any) -> None:
        """Compile in a thread: the worker's event loop keeps answering the scheduler
        (heartbeats) for the half minute a cold compile takes, instead of being reported
        unresponsive."""
        import asyncio

        log = logging.getLogger("distributed.worker")
        log.info("dynrl: compiling the engine (%s) before taking tasks (cache %s)",
                 warmup.names(self.full),
                 "warm: loading it" if all(warmup.cached(v) for v in self.full)
                 else "cold: 15-40 s of CPU")
        dt = await asyncio.get_running_loop().run_in_executor(
            None, lambda: warmup.warm_up(geometry=True, full=self.full))
        log.info("dynrl: engine ready in %.1f s", dt)


def register(client: Any, say: warmup.Say | None = None,
             full: tuple[bool, ...] = warmup.BOTH) -> float:
    """Register :class:`WarmUpPlugin` (compiling the kernels ``full``) on ``client``'s
    cluster and wait until every worker ran it; returns the seconds that took."""
    import time

    t0 = time.perf_counter()
    if say is not None:
        say(f"warming up {len(client.nthreads())} Dask worker(s): each compiles the engine "
            "or loads it from its cache ...")
    client.register_plugin(WarmUpPlugin(tuple(full)), name=WarmUpPlugin.name)
    return time.perf_counter() - t0

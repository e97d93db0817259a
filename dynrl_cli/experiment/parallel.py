"""Executing runs: in this process, on local worker processes, or on a Dask cluster.

The unit of work is a *task*: a list of runs that share one world, stepped together by
one lockstep engine (up to 31 at once). Whoever executes a task writes each run the
moment it finishes (:func:`write_run`), so a killed sweep loses at most the runs in
flight. A run's results depend only on its spec, so any split into tasks, and any
number of workers, gives the same table.

Besides its Parquet file, every finished run leaves its manifest row, written atomically
*before* the Parquet (the completion mark). The manifest is rebuilt from those rows and
replaced atomically (:func:`~dynrl_cli.experiment.store.rebuild_manifest`), so a reader
never sees a half-written manifest and it never lists a run whose table is missing.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import queue as queue_mod
import re
import signal
import socket
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from dynrl_cli.experiment import runner, store, warmup
from dynrl_cli.experiment.engine import RunResult
from dynrl_cli.world.physics import MAX_SLOTS

Progress = Callable[[int, int, int], None]
Task = list[runner.PreparedRun]


class SweepError(RuntimeError):
    """Work that cannot go on (a worker died, the cluster is unreachable); for the user."""


# ---------------------------------------------------------------------------------------
# Planning and writing


def plan_tasks(runs: Sequence[runner.PreparedRun], n_workers: int, max_batch: int = MAX_SLOTS
               ) -> list[Task]:
    """Split ``runs`` into tasks of runs sharing a world.

    Tasks are as large as possible (full lockstep batches are the fastest) but no
    larger than needed to give each of ``n_workers`` workers work: the size is
    ``min(max_batch, ceil(units / n_workers))`` computations, where runs with the same
    :func:`~dynrl_cli.experiment.runner.identity` are one computation and share a task.
    A world's computations are dealt round-robin over its tasks so that tasks cost about
    the same; the order within a task does not change any result.
    """
    if not runs:
        return []
    # runs that compute the same thing (runner.identity) stay together, computed once
    units = runner.same_runs(runs)
    size = max(1, min(max_batch, math.ceil(len(units) / max(1, n_workers))))
    groups: dict[str, list[list[runner.PreparedRun]]] = {}
    for u in units:
        groups.setdefault(u[0].world_key, []).append(u)
    tasks: list[tuple[int, Task]] = []
    for us in groups.values():
        n = math.ceil(len(us) / size)
        for j in range(n):
            part = us[j::n]
            tasks.append((sum(u[0].spec.episodes for u in part), [r for u in part for r in u]))
    tasks.sort(key=lambda t: -t[0])
    return [t for _, t in tasks]


def write_run(out: Path, run: runner.PreparedRun, res: RunResult) -> dict[str, Any]:
    """Write one finished run: its manifest row, its snapshots, then its Parquet."""
    row = runner.manifest_row(run, res)
    row["host"] = socket.gethostname()
    row["values"] = dict(run.columns)
    store.write_manifest_row(out, run.key, row)
    runner.write_result(out, res, run.config_hash, run.columns, run.metadata())
    return row


# ---------------------------------------------------------------------------------------
# The task, as a worker runs it


_QUEUE: Any = None  # the local pool's progress queue, set in each worker process


#: Seconds between a worker's checks that its parent is still alive.
PARENT_CHECK_S = 0.5


def _die_with_parent(parent: int) -> None:
    """End this process when the process ``parent`` ends, however it ends (SIGKILL and
    the OOM killer included), so no worker writes into a folder whose lock is gone.

    On Linux the kernel sends SIGKILL at the parent's death (``PR_SET_PDEATHSIG``);
    everywhere a daemon thread also checks every :data:`PARENT_CHECK_S` seconds that the
    parent is still this process's parent.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_CHECK_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="dynrl-parent-watch", daemon=True).start()


def _init_worker(q: Any, parent: int | None = None) -> None:
    global _QUEUE
    _QUEUE = q
    # Ctrl-C goes to the whole process group: let the main process alone handle it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        _die_with_parent(parent)


class _Sink:
    """Adds up engine progress and sends it on at most every ``every_s`` seconds."""

    def __init__(self, put: Callable[[tuple[int, int, int]], None] | None, every_s: float) -> None:
        self.put = put
        self.every_s = every_s
        self.acc = [0, 0, 0]
        self.last = time.monotonic()

    def __call__(self, steps: int, episodes: int, runs: int) -> None:
        self.acc[0] += steps
        self.acc[1] += episodes
        self.acc[2] += runs
        if runs or time.monotonic() - self.last >= self.every_s:
            self.flush()

    def flush(self) -> None:
        if self.put is not None and any(self.acc):
            try:
                self.put((self.acc[0], self.acc[1], self.acc[2]))
            except Exception:  # noqa: BLE001 - progress is best effort, results are not
                self.put = None
        self.acc = [0, 0, 0]
        self.last = time.monotonic()


#: Seconds between a Dask task's progress reports (each goes through the scheduler).
DASK_REPORT_S = 1.0


def run_task(out: str, runs: Task, queue_name: str | None = None, staging: str | None = None,
             task: int = 0) -> list[dict[str, Any]]:
    """Execute one task in this process, writing each run as it finishes.

    Progress goes to the local pool's queue, or to the Dask queue ``queue_name`` (each
    report tagged with ``task`` and this attempt, so that a retried task is not counted
    twice). With ``staging`` (a Dask sweep's), every file is written through that folder
    (:func:`~dynrl_cli.experiment.store.staged`): once the sweep has fenced it off, this
    task writes nothing more. Returns the manifest rows of the runs.

    Raises:
        SweepError: when the results folder is not visible here (on a cluster it must
            be on a filesystem that every worker shares).
    """
    path = Path(out)
    if not store.config_path(path).is_file():
        raise SweepError(f"results folder {out} is not visible on worker host {socket.gethostname()}; "
                         "it must be on a filesystem shared by all workers")
    if queue_name is not None:
        from distributed import Queue

        attempt = uuid.uuid4().hex
        put = Queue(queue_name).put
        sink = _Sink(lambda item: put((*item, task, attempt)), every_s=DASK_REPORT_S)
    else:
        sink = _Sink(_QUEUE.put if _QUEUE is not None else None, every_s=0.2)
    rows: list[dict[str, Any]] = []
    with store.staged(Path(staging)) if staging is not None else contextlib.nullcontext():
        runner.execute(runs, lambda r, res: rows.append(write_run(path, r, res)), on_progress=sink)
    sink.flush()
    return rows


# ---------------------------------------------------------------------------------------
# Backends: each has the signature (out, runs, on_progress) once configured


def run_inprocess(out: Path, runs: Sequence[runner.PreparedRun], on_progress: Progress) -> None:
    """Execute ``runs`` here, in batches of up to 31 runs sharing a world."""
    def on_result(r: runner.PreparedRun, res: RunResult) -> None:
        write_run(out, r, res)

    runner.execute(runs, on_result, on_progress=on_progress)


def _drain(q: Any, on_progress: Progress) -> None:
    while True:
        try:
            steps, episodes, runs = q.get_nowait()
        except queue_mod.Empty:
            return
        on_progress(steps, episodes, runs)


def run_local(out: Path, runs: Sequence[runner.PreparedRun], on_progress: Progress,
              workers: int) -> None:
    """Execute ``runs`` on ``workers`` fresh ("spawn") processes of this machine.

    With one worker, or when the runs make a single task, they run in this process.

    Raises:
        SweepError: when a task fails or a worker process dies; finished runs are saved.
    """
    tasks = plan_tasks(runs, workers)
    if workers <= 1 or len(tasks) <= 1:
        run_inprocess(out, runs, on_progress)
        return
    # here, once: the workers then load the cache, none compiles
    warmup.ensure_compiled(full=warmup.variants([r.spec for r in runs]))
    ctx = mp.get_context("spawn")  # no fork: the parent has numba and Pymunk state
    q = ctx.Queue()
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx,
                               initializer=_init_worker, initargs=(q, os.getpid()))
    clean = False
    try:
        pending: set[Future[list[dict[str, Any]]]] = {pool.submit(run_task, str(out), t) for t in tasks}
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for f in done:  # first: after a worker died mid-report, the queue is not safe to read
                _task_result(f)
            _drain(q, on_progress)
        time.sleep(0.05)  # let the queue's feeder threads deliver the last reports
        _drain(q, on_progress)
        clean = True
    finally:
        if not clean:  # stop runs in flight now instead of letting them finish unseen
            for p in list(getattr(pool, "_processes", {}).values()):
                p.terminate()
        pool.shutdown(wait=clean, cancel_futures=True)
        q.close()  # free the queue's semaphores now, not in a finalizer that may not run
        q.join_thread()


def _task_result(f: Future[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    try:
        return f.result()
    except BrokenProcessPool:
        raise SweepError("a worker process died (out of memory, or killed); finished runs are saved, "
                         "run the same command to resume") from None
    except SweepError:
        raise
    except OSError as exc:  # a full disk or a folder that became unwritable, in a worker
        raise SweepError(store.os_error(exc)) from exc
    except Exception as exc:
        raise SweepError(f"a run task failed: {type(exc).__name__}: {exc}; finished runs are saved "
                         "(use --workers 1 to see the full traceback)") from exc


#: Seconds to wait for a Dask scheduler to answer before giving up.
CONNECT_TIMEOUT_S = 10.0


_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


def address_problem(address: str) -> str | None:
    """Why ``address`` is not a Dask scheduler address (``[tcp://]HOST:PORT``), or None."""
    m = _ADDRESS.fullmatch(address.strip())
    if m is None:
        return "expected [tcp://]HOST:PORT"
    if not 1 <= int(m.group(2)) <= 65535:
        return "the port must be in 1..65535"
    return None


def connect(address: str, timeout_s: float | None = None) -> Any:
    """A ``distributed.Client`` connected to the scheduler at ``address``.

    Raises:
        SweepError: when the address is malformed, Dask is not installed or the
            scheduler does not answer within ``timeout_s`` seconds (default
            :data:`CONNECT_TIMEOUT_S`).
    """
    from dynrl_cli.yamlio import show

    problem = address_problem(address)
    if problem:  # checked first: a half-made Client prints a traceback when collected
        raise SweepError(f"--scheduler {show(address)}: not a scheduler address ({problem}), "
                         "e.g. tcp://10.0.0.5:8786")
    try:
        import distributed
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'dask[distributed]' "
                         "(or, from a clone of dynrl, pip install '.[dask]')") from None
    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    # in a thread, with a deadline of our own: Dask's timeout covers the connection, not a
    # peer that accepts it and then never answers (that would wait forever)
    box: dict[str, Any] = {}
    gave_up = threading.Event()

    def attempt() -> None:
        try:
            client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
        except Exception as exc:  # OSError, TimeoutError, ValueError, a non-Dask peer's garbage
            box["error"] = exc
            return
        if gave_up.is_set():  # too late: nobody will use it
            with contextlib.suppress(Exception):
                client.close()
        else:
            box["client"] = client

    thread = threading.Thread(target=attempt, name="dynrl-dask-connect", daemon=True)
    thread.start()
    thread.join(timeout_s + 1.0)
    if thread.is_alive():
        gave_up.set()
        raise SweepError(f"cannot reach the Dask scheduler at {address} (waited {timeout_s:g} s): "
                         "no answer (something accepts connections there but does not answer "
                         "as a Dask scheduler)")
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    msg = (str(exc).splitlines()[0] if str(exc) else type(exc).__name__) if exc else "no client"
    raise SweepError(f"cannot reach the Dask scheduler at {address} "
                     f"(waited {timeout_s:g} s): {msg}") from None


def run_dask(out: Path, runs: Sequence[runner.PreparedRun], on_progress: Progress,
             client: Any, workers: int | None = None) -> None:
    """Execute ``runs`` as tasks on the Dask cluster of ``client``.

    The tasks are planned for ``workers`` parallel slots (default: the threads the
    cluster has now). Workers write the results themselves, so ``out`` must be on a
    filesystem they all see.

    Raises:
        SweepError: when a task fails or the cluster goes away; finished runs are saved.
    """
    from distributed import Queue

    from dynrl_cli.experiment import dask_warmup

    # every worker compiles the kernels these runs need before it takes a task
    dask_warmup.register(client, say=warmup.to_stderr, full=warmup.variants([r.spec for r in runs]))
    n = workers or sum(client.nthreads().values()) or 1
    tasks = plan_tasks(runs, n)
    qname = f"dynrl-progress-{uuid.uuid4().hex}"
    q = Queue(qname, client=client)
    staging = store.new_staging(out)
    futures = [client.submit(run_task, str(out), t, qname, str(staging), i, pure=False)
               for i, t in enumerate(tasks)]
    pending = list(futures)
    counted = _AttemptCounter(on_progress)
    clean = False
    try:
        while pending:
            time.sleep(0.2)
            for item in q.get(batch=True):
                counted(*item)
            still = []
            for f in pending:
                if not f.done():
                    still.append(f)
                    continue
                try:
                    f.result()
                except SweepError:
                    raise
                except Exception as exc:
                    raise SweepError(f"a run task failed on the cluster: {type(exc).__name__}: {exc}; "
                                     "finished runs are saved, run the same command to resume") from exc
            pending = still
        for item in q.get(batch=True):
            counted(*item)
        clean = True
    finally:
        if not clean:
            with contextlib.suppress(Exception):
                client.cancel(futures)
        # whatever still runs on the workers (a cancelled task does not stop at once)
        # writes nothing from now on: the lock may be released after this line
        store.fence(staging)
        with contextlib.suppress(Exception):  # the queue lives on the scheduler; free it
            q.close()


class _AttemptCounter:
    """Passes a Dask sweep's progress on, counting each task once: when a task is run
    again (its worker died), what its earlier attempt reported is taken back, and late
    reports of that attempt are dropped, so the bar ends at the total."""

    def __init__(self, on_progress: Progress) -> None:
        self.on_progress = on_progress
        self.current: dict[int, str] = {}
        self.replaced: set[tuple[int, str]] = set()
        self.sums: dict[int, list[int]] = {}

    def __call__(self, steps: int, episodes: int, runs: int, task: int = -1, attempt: str = "") -> None:
        if task < 0:  # untagged (a local pool's report)
            self.on_progress(steps, episodes, runs)
            return
        if (task, attempt) in self.replaced:
            return
        known = self.current.get(task)
        if known is not None and known != attempt:
            back = self.sums[task]
            self.on_progress(-back[0], -back[1], -back[2])  # the task starts again from zero
            self.replaced.add((task, known))
            self.sums[task] = [0, 0, 0]
        self.current[task] = attempt
        s = self.sums.setdefault(task, [0, 0, 0])
        s[0] += steps
        s[1] += episodes
        s[2] += runs
        self.on_progress(steps, episodes, runs)

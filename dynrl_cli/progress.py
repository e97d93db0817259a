"""Progress of long work on stderr: episodes done of total, runs done, steps/s, time left.

On a terminal it is a rich progress bar. Anywhere else (a log file, CI, a batch job) it
is a plain line every few seconds (``DYNRL_PROGRESS_EVERY`` seconds, default 10), so a
log shows how far a sweep is while it runs. Before the first episode is done it says
why nothing moves yet: numba compiling the kernel (the first run after an install or
an edit), or Dask workers starting.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import TextIO

COMPILING = "compiling the kernel (first run on this machine, 15-40 s)..."
DASK_WARMUP = ("waiting for the Dask workers to start (fresh workers load and compile the "
               "kernels: under a minute)...")


def workers_starting(n: int) -> str:
    """The note shown until the first episode ends on ``n`` local worker processes."""
    return (f"starting {n} worker processes (each loads the engine, a few seconds; the first on "
            "this machine compiles it)...")


def kernel_is_compiled() -> bool:
    """Whether numba's cache folder holds the compiled engine kernel (if not, the first
    run compiles it: 15 s for the lean kernel, 25 s for the full one)."""
    d = os.environ.get("NUMBA_CACHE_DIR")
    if not d:
        return True  # the user's own cache setting: nothing to say
    return any(Path(d).rglob("kernel.advance*.nbi"))


def _duration(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


def _every_s() -> float:
    try:
        v = float(os.environ.get("DYNRL_PROGRESS_EVERY", "10"))
    except ValueError:
        return 10.0
    return v if v > 0 else 10.0


class EpisodeProgress:
    """Context manager; ``update(steps, episodes, runs)`` adds what was just finished.

    Args:
        total_episodes, total_runs: the work to do.
        label: the name shown (the experiment's or sweep's).
        quiet: show nothing.
        dask: the work runs on a Dask cluster (say so while the workers start).
        workers: the local worker processes it runs on (say so while they start; 0: this
            process).

    The time left is estimated from agent steps, not episodes: early episodes are long
    (the agent has not learnt the way) and late ones short, so episodes done per second
    rise as learning goes on, and an estimate from them is far too long at first. The
    estimate is the episodes left times the steps per episode of the most recent
    updates, at the steps per second so far.
        stream: where to write (default ``sys.stderr``); plain lines unless it is a terminal.
    """

    def __init__(self, total_episodes: int, total_runs: int, label: str = "running",
                 quiet: bool = False, dask: bool = False, stream: TextIO | None = None,
                 every_s: float | None = None, workers: int = 0) -> None:
        self.quiet = quiet
        self.label = label
        self.total_episodes = total_episodes
        self.total_runs = total_runs
        #: The work was interrupted: the last line says "stopped", not "done".
        self.stopped = False
        self.runs = 0
        self.steps = 0
        self.episodes = 0
        self.t0 = time.perf_counter()
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s if every_s is not None else _every_s()
        self.waiting = ""
        if not quiet and total_episodes:
            if dask:
                self.waiting = DASK_WARMUP
            elif workers > 1:
                self.waiting = workers_starting(workers)
            elif not kernel_is_compiled():
                self.waiting = COMPILING
        self._recent: list[tuple[float, int, int]] = []  # (time, steps, episodes) of updates
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._progress: object | None = None
        self._task: object | None = None
        self._plain = not quiet and not _is_terminal(self.stream)
        if not quiet and not self._plain:
            self._rich_bar()

    def _rich_bar(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
                    Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        prog = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(bar_width=10),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} ep · {task.fields[runs]} runs · "
                       "{task.fields[rate]}/s ·"),
            TimeElapsedColumn(),
            TextColumn("elapsed · {task.fields[left]} {task.fields[note]}"),
            console=Console(file=self.stream),
            transient=False,
        )
        self._task = prog.add_task(self.label, total=self.total_episodes,
                                   runs=f"0/{self.total_runs}", rate="-", left="-:-- left",
                                   note=self.waiting)
        self._progress = prog

    def __enter__(self) -> EpisodeProgress:
        self.t0 = time.perf_counter()
        if self._progress is not None:
            self._progress.start()  # type: ignore[attr-defined]
        elif self._plain:
            self._write(f"{self.label}: {self.total_runs} runs, {self.total_episodes:,} episodes")
            if self.waiting:
                self._write(f"{self.label}: {self.waiting}")
            self._thread = threading.Thread(target=self._loop, name="dynrl-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.stop()  # type: ignore[attr-defined]
        if et is not None:
            self.stopped = True
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._write(self.line(final=True))

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed or full stream: progress is best effort
            pass

    def _loop(self) -> None:
        while not self._stop.wait(self.every_s):
            self._write(self.line())

    def line(self, final: bool = False) -> str:
        """The plain progress line: episodes, runs, steps/s, elapsed and time left."""
        with self._lock:
            eps, runs, steps = self.episodes, self.runs, self.steps
        dt = max(1e-9, time.perf_counter() - self.t0)
        total = max(1, self.total_episodes)
        parts = [f"{self.label}: {eps:,}/{self.total_episodes:,} episodes ({100 * eps / total:.0f}%)",
                 f"runs {runs}/{self.total_runs}", f"{steps / dt:,.0f} steps/s",
                 f"{_duration(dt)} elapsed"]
        if final:  # "stopped" after an interruption: the message that follows says why
            word = "stopped" if self.stopped else "done"
            parts[0] = f"{self.label}: {word}, {eps:,}/{self.total_episodes:,} episodes"
        elif eps == 0 and self.waiting:
            parts.append(self.waiting)
        elif eps:
            left = self.seconds_left()
            if left is not None:
                parts.append(f"about {_duration(left)} left")
        return ", ".join(parts)

    #: Seconds of updates the steps per episode of the estimate are taken from.
    RECENT_S = 30.0

    def seconds_left(self) -> float | None:
        """The estimated time to finish (see the class), or None before any episode ends."""
        with self._lock:
            eps, steps, recent = self.episodes, self.steps, list(self._recent)
        dt = time.perf_counter() - self.t0
        if not eps or not steps or dt <= 0:
            return None
        r_steps = sum(x[1] for x in recent)
        r_eps = sum(x[2] for x in recent)
        per_episode = r_steps / r_eps if r_eps else steps / eps
        return (self.total_episodes - eps) * per_episode / (steps / dt)

    def update(self, steps: int, episodes: int, runs: int) -> None:
        now = time.perf_counter()
        with self._lock:
            self.steps += steps
            self.runs += runs
            self.episodes += episodes
            self._recent.append((now, steps, episodes))
            while len(self._recent) > 1 and self._recent[0][0] < now - self.RECENT_S:
                self._recent.pop(0)
        if self._progress is not None and self._task is not None:
            dt = max(1e-9, time.perf_counter() - self.t0)
            self._progress.update(self._task, advance=episodes,  # type: ignore[attr-defined]
                                  runs=f"{self.runs}/{self.total_runs}",
                                  rate=f"{self.steps / dt:,.0f}",
                                  left=_left_text(self.seconds_left()),
                                  note="" if self.episodes else self.waiting)


def _left_text(s: float | None) -> str:
    return "-:-- left" if s is None else f"{_duration(s)} left"


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False

"""A progress bar on stderr for long work: episodes done of total, steps/s, time left."""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


class EpisodeProgress:
    """Context manager; ``update(steps, episodes, runs)`` adds what was just finished."""

    def __init__(self, total_episodes: int, total_runs: int, label: str = "running",
                 quiet: bool = False) -> None:
        self.quiet = quiet
        self.total_runs = total_runs
        self.runs = 0
        self.steps = 0
        self.t0 = time.perf_counter()
        self._progress: Progress | None = None
        self._task: TaskID | None = None
        if not quiet:
            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("episodes · runs {task.fields[runs]} · {task.fields[rate]} steps/s"),
                TimeElapsedColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self._task = self._progress.add_task(label, total=total_episodes,
                                                 runs=f"0/{total_runs}", rate="-")

    def __enter__(self) -> EpisodeProgress:
        if self._progress is not None:
            self._progress.start()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.stop()

    def update(self, steps: int, episodes: int, runs: int) -> None:
        self.steps += steps
        self.runs += runs
        if self._progress is not None and self._task is not None:
            dt = max(1e-9, time.perf_counter() - self.t0)
            self._progress.update(self._task, advance=episodes,
                                  runs=f"{self.runs}/{self.total_runs}",
                                  rate=f"{self.steps / dt:,.0f}")

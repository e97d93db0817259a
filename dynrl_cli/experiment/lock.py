"""The lock of a results folder: one writer at a time, whatever the command.

``dynrl run`` and ``dynrl sweep`` both hold :func:`results_lock` on their ``--out`` from
before they look at what the folder holds (and before ``--force`` deletes anything)
until their last file is written. The lock is an ``flock`` on ``DIR/.lock``: the OS
drops it when the process ends, however it ends, so a killed command never blocks
its resume; the worker processes of a sweep end with it (see
:mod:`dynrl_cli.experiment.parallel`), so nothing writes once the lock is free.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

LOCK = ".lock"


class LockedError(RuntimeError):
    """Another process writes the folder; the message is for the user."""


@contextlib.contextmanager
def results_lock(out: Path) -> Iterator[None]:
    """Hold the exclusive lock of the results folder ``out`` (which must exist).

    Raises:
        LockedError: when another process holds it.
        OSError: when the lock file cannot be created (a read-only folder).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fh = open(out / LOCK, "a")  # noqa: SIM115 - held for the block's duration
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockedError(f"another dynrl command is writing to {out}; wait for it to "
                              "finish or use another --out") from None
        yield
    finally:
        fh.close()


def is_locked(out: Path) -> bool:
    """Whether some process holds the lock of ``out`` now (for tests and diagnostics)."""
    try:
        with results_lock(out):
            return False
    except LockedError:
        return True

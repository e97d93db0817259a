"""How the commands fail: one ``error:`` line per problem, exit status 1, no traceback.

Also the shared handling of interruptions: SIGTERM (sent by ``timeout``, a batch
scheduler, ``kill``) is treated like Ctrl-C, so ``run`` and ``sweep`` stop their
workers, keep what is finished and print how to resume.
"""

from __future__ import annotations

import contextlib
import errno
import signal
import threading
from collections.abc import Iterator
from typing import Any, NoReturn

import typer

#: Exit status after Ctrl-C, and after SIGTERM (128 + the signal number).
EXIT_INTERRUPT = 130
EXIT_TERMINATED = 143


def fail(msg: str) -> NoReturn:
    """Print ``msg`` to stderr, each of its lines prefixed ``error:``; exit with status 1."""
    for line in msg.splitlines() or [""]:
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(1)


def warn(msg: str) -> None:
    """Print a warning (legal but probably not meant) to stderr; nothing stops."""
    typer.echo(f"warning: {msg}", err=True)


def note(msg: str) -> None:
    typer.echo(f"note: {msg}", err=True)


def os_error(exc: OSError, doing: str = "write") -> str:
    """One line for a failed file operation: which file, and what the OS said."""
    name = exc.filename if exc.filename is not None else "a file"
    if exc.errno == errno.ENOSPC:
        return (f"no space left on the device while writing {name}; finished runs are saved: "
                "free some space and run the same command to resume")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"cannot {doing} {name}: {exc.strerror} (check the folder's permissions, or use another --out)"
    return f"cannot {doing} {name}: {exc.strerror or exc}"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread where Ctrl-C would raise KeyboardInterrupt."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (a KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def interrupted(exc: BaseException, saved: str) -> NoReturn:
    """After Ctrl-C or SIGTERM: say what is saved and how to resume; exit 130 or 143."""
    what = "terminated" if isinstance(exc, Terminated) else "interrupted"
    typer.echo(f"{what}; {saved}, run the same command to resume", err=True)
    raise typer.Exit(EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPT)

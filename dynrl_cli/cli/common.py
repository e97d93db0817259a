"""What every command shares: the one error exit, interruptions, the common options.

How the commands fail: one ``error:`` line per problem, exit status 1, no traceback
(:func:`fail`, the only one of the package). SIGTERM (sent by ``timeout``, a batch
scheduler, ``kill``) is treated like Ctrl-C, so ``run`` and ``sweep`` stop their
workers, keep what is finished and print how to resume (:func:`library_call`).

Nothing below the CLI imports this module; it imports only typer at load time, so
``dynrl --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any, NoReturn, TypeVar

import typer

#: Exit status after Ctrl-C, and after SIGTERM (128 + the signal number).
EXIT_INTERRUPT = 130
EXIT_TERMINATED = 143

T = TypeVar("T")

# ---------------------------------------------------------------------------------------
# Options more than one command takes

QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Replace results of a different config in --out.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
#: The config of ``run``, ``sweep``, ``config show`` and ``animate``: a positional argument,
#: with ``--config`` / ``-c`` kept as an alias (:func:`config_arg` picks the one given).
ConfigArg = Annotated[str | None, typer.Argument(
    metavar="CONFIG", show_default=False,
    help="A config or sweep YAML file, or the name of one that ships with dynrl (e.g. paper, pd, "
         "no_change; dynrl config list shows them).")]
ConfigOpt = Annotated[str | None, typer.Option(
    "--config", "-c", metavar="CONFIG", show_default=False, help="The same as the CONFIG argument.")]
#: ``--set`` of ``run`` and ``config show``.
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a config key (dotted path; value parsed as YAML), e.g. --set seeds=[0,1].")]


# ---------------------------------------------------------------------------------------
# Messages and the error exit


def fail(msg: str) -> NoReturn:
    """Print ``msg`` to stderr, each of its lines prefixed ``error:``; exit with status 1."""
    for line in msg.splitlines() or [""]:
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(1)


def config_arg(positional: str | None, option: str | None) -> str:
    """The config a command was given, as its argument or with ``--config``; exactly one."""
    if positional is not None and option is not None and positional != option:
        fail(f"two configs given ({positional} and --config {option}); give one")
    given = positional if positional is not None else option
    if given is None:
        fail("no config given: name one, e.g. dynrl run paper or dynrl run my.yaml "
             "(dynrl config list shows the configs that ship)")
    return given


def warn(msg: str) -> None:
    """Print a warning (legal but probably not meant) to stderr; nothing stops."""
    typer.echo(f"warning: {msg}", err=True)


def note(msg: str) -> None:
    typer.echo(f"note: {msg}", err=True)


def echo_err(msg: str) -> None:
    """A line on stderr (the notes and warnings the library passes up); on a terminal
    wrapped between words at its width (a log or a pipe keeps whole lines)."""
    typer.echo(wrap_for_terminal(msg, sys.stderr), err=True)


def wrap_for_terminal(msg: str, stream: Any) -> str:
    """``msg`` wrapped between words at the terminal's width when ``stream`` is a
    terminal; otherwise as it is."""
    import shutil
    import textwrap

    try:
        tty = bool(stream.isatty())
    except (AttributeError, ValueError):
        tty = False
    if not tty:
        return msg
    width = max(40, shutil.get_terminal_size().columns)
    return "\n".join(textwrap.wrap(msg, width, subsequent_indent="  ", break_on_hyphens=False,
                                   break_long_words=False)) or msg


def os_error(exc: OSError, doing: str = "write", runs: bool = True) -> str:
    """One line for a failed file operation: which file, and what the OS said
    (:func:`dynrl_cli.experiment.store.os_error`)."""
    from dynrl_cli.experiment.store import os_error as message

    return message(exc, doing, runs)


def file_problem(path: str | Path, example: str) -> str | None:
    """Why a file to write, ``path`` (an ``--out``), cannot be written; checked before
    any work: an empty, ``~`` or overlong path, a folder, a parent that is a file, or a
    folder that cannot be written (permissions, a read-only file system). None if it can."""
    import os

    from dynrl_cli.config import path_problem

    problem = path_problem(str(path))
    if problem:
        return problem
    p = Path(path)
    if p.is_dir():
        return f"is a folder; give a file name such as {example}"
    anc = p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        return f"{anc} is a file, not a folder"
    if not os.access(anc, os.W_OK | os.X_OK):
        return f"cannot write in {anc} (permission denied or a read-only file system)"
    return None


# ---------------------------------------------------------------------------------------
# Interruptions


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


def library_call(call: Callable[[], T], out: Path | None) -> T:
    """Run ``call`` (``api.run_to_dir`` or ``api.sweep_to_dir``) the way ``run`` and
    ``sweep`` do: SIGTERM as Ctrl-C, each user error as :func:`fail`'s message, an
    interruption as what is saved and how to resume."""
    from dynrl_cli.api import RunInterrupted
    from dynrl_cli.config import ConfigError
    from dynrl_cli.experiment import lock, parallel, store
    from dynrl_cli.world.layout import LayoutError

    try:
        with sigterm_as_interrupt():
            return call()
    except (ConfigError, LayoutError, store.ResultsDirError, store.ResultsReadError,
            parallel.SweepError, lock.LockedError) as exc:
        fail(str(exc))
    except OSError as exc:
        fail(os_error(exc, "write" if out is not None and out.is_dir() else "create"))
    except RunInterrupted as exc:
        interrupted(Terminated() if exc.terminated else exc, exc.saved)

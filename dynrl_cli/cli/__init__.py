"""The ``dynrl`` command line: the Typer app; one module per command registers on it.

Each command is thin wiring: it parses its options, makes one call into the library
(:mod:`dynrl_cli.api` or :mod:`dynrl_cli.analysis`) and prints. User errors (bad config,
missing file, refused output folder) print one clear message to stderr and exit with
status 1, never a traceback (:func:`dynrl_cli.cli.common.fail`).

The command modules import only typer when loaded; everything else is imported inside
the command, so ``dynrl --version`` and ``dynrl --help`` start fast.
"""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from dynrl_cli import __version__
from dynrl_cli.cli import animate, bench, compile, config_show, findings, layout, plot, run, sweep

app = typer.Typer(
    name="dynrl",
    help="Reinforcement learning in environments that change while the agent learns.\n\n"
         "Example: dynrl run quick",
    no_args_is_help=True,
    add_completion=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dynrl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False
          ) -> None:
    """Reinforcement learning in environments that change while the agent learns."""


app.command(name="run")(run.run)
app.command(name="bench")(bench.bench)
app.command(name="sweep")(sweep.sweep)
app.command(name="plot")(plot.plot)
app.add_typer(config_show.config_app, name="config")
app.command(name="layout")(layout.layout)
app.command(name="findings")(findings.findings)
app.command(name="compile")(compile.compile_)
app.command(name="animate")(animate.animate)


def _reflow(doc: str) -> str:
    """A docstring as help text the terminal can wrap: the lines of each paragraph joined
    (the source keeps them under 92 columns, which a narrow terminal would break again
    mid-line); indented blocks such as the examples stay as they are."""
    out = []
    for para in doc.split("\n\n"):
        lines = para.split("\n")
        out.append(para if any(ln.startswith(" ") for ln in lines)
                   else " ".join(ln.strip() for ln in lines))
    return "\n\n".join(out)


def _reflow_help(t: typer.Typer) -> None:
    import inspect

    for info in t.registered_commands:
        doc = info.help or (inspect.getdoc(info.callback) if info.callback else None)
        if doc:
            info.help = _reflow(doc)
    for group in t.registered_groups:
        if group.typer_instance is not None:
            _reflow_help(group.typer_instance)


_reflow_help(app)


def main() -> None:
    """The ``dynrl`` command in this process; ends with ``SystemExit`` like any Typer app."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted; finished runs are saved, run the same command to resume",
                   err=True)
        sys.exit(130)


def entry() -> None:
    """Console-script entry point: :func:`main`, then :func:`fast_exit`."""
    try:
        main()
    except SystemExit as exc:
        fast_exit(exc.code)
    fast_exit(0)


def fast_exit(code: object) -> None:
    """End the process with ``code`` without the interpreter's teardown.

    After a command that used the engine, Python's teardown (freeing numba's compiled
    functions and their LLVM objects one by one, then every module) takes 0.2-0.5 s, a
    quarter of a short ``dynrl run``. Everything a normal exit does that matters is done
    first: the ``atexit`` handlers (multiprocessing's children, logging) run and both
    streams are flushed; results are already on disk (written atomically, closed). When a
    non-daemon thread is still alive, or ``DYNRL_SLOW_EXIT`` is set, it exits normally.
    """
    import atexit
    import os
    import threading

    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # SystemExit("message"): printed, status 1, as Python does
        print(code, file=sys.stderr)
        status = 1
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and t.is_alive() and not t.daemon]
    if others or os.environ.get("DYNRL_SLOW_EXIT"):
        sys.exit(status)
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: nothing more can be said
        status = status or 1
    os._exit(status)

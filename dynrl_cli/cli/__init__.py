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

from dynrl_cli._version import __version__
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
    """Console-script entry point: :func:`main`, ending the process the normal way."""
    main()

"""The ``dynrl`` command line: thin wiring over the library; no numerics here.

User errors (bad config, missing file, refused output folder) print one clear message
to stderr and exit with status 1, never a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer

from dynrl_cli import __version__

app = typer.Typer(
    name="dynrl",
    help="Reinforcement learning in environments that change while the agent learns.\n\n"
         "Example: dynrl run --config configs/pd.yaml --set episodes=300",
    no_args_is_help=True,
    add_completion=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
)

SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a config key (dotted path; value parsed as YAML), e.g. --set seeds=[0,1].")]


def fail(msg: str) -> NoReturn:
    from dynrl_cli.cli_errors import fail as _fail

    _fail(msg)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dynrl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False
          ) -> None:
    """Reinforcement learning in environments that change while the agent learns."""


@app.command()
def run(
    config: Annotated[Path, typer.Option("--config", "-c", help="Run config YAML file.")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Results folder (default: results/NAME-HASH, from the config name and hash).")] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace results of a different config in --out.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Run one experiment: every seed of a config; write the per-episode table.

    Writes DIR/config.yaml (the resolved config and the package version), one Parquet
    file per seed under DIR/runs/ (with the resolved config in its metadata) and
    DIR/manifest.jsonl; seeds already complete in DIR are skipped.

    Example:

        dynrl run --config configs/pd.yaml --set episodes=300 --set change.start_episode=100
    """
    from dynrl_cli import cli_errors
    from dynrl_cli.api import RunInterrupted, run_to_dir
    from dynrl_cli.cli_output import run_summary
    from dynrl_cli.config import ConfigError
    from dynrl_cli.experiment import lock, store
    from dynrl_cli.world.layout import LayoutError

    try:
        with cli_errors.sigterm_as_interrupt():
            outcome = run_to_dir(config, overrides=set_ or [], out=out, force=force, quiet=quiet,
                                 echo=lambda m: typer.echo(m, err=True))
    except (ConfigError, LayoutError, store.ResultsDirError, store.ResultsReadError,
            lock.LockedError) as exc:
        fail(str(exc))
    except OSError as exc:
        fail(cli_errors.os_error(exc, "write" if out is not None and out.is_dir() else "create"))
    except RunInterrupted as exc:
        cli_errors.interrupted(cli_errors.Terminated() if exc.terminated else exc, exc.saved)
    run_summary(outcome, json_out)


@app.command()
def bench(
    runs: Annotated[int, typer.Option("--runs", min=1, max=2000, help="Runs in the workload.")] = 31,
    episodes: Annotated[int, typer.Option("--episodes", min=2, help="Episodes per run.")] = 20,
    reference_runs: Annotated[int | None, typer.Option(
        "--reference-runs", min=2, help="Run the slow reference on only the first N runs.")] = None,
    scaling: Annotated[bool, typer.Option(
        "--scaling", help="Also time the engine on 31, 62, 124 and 248 runs.")] = False,
    repeat: Annotated[int, typer.Option(
        "--repeat", min=1, max=20,
        help="Measure N side-by-side pairs (engine, then reference) and report the "
             "median ratio; on a shared machine one pair can be off by a third.")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    vector: Annotated[bool, typer.Option(
        "--vector", help="Instead: the native Gymnasium vector env against SyncVectorEnv, "
                         "--runs envs, random actions.")] = False,
    whole_process: Annotated[bool, typer.Option(
        "--whole-process", help="Instead: `dynrl run` of 31 seeds x 150 episodes (change at 50 "
                                "over 20) as a whole process, against the reference loop.")] = False,
    cold_start: Annotated[bool, typer.Option(
        "--cold-start", help="Instead: cold compile, first and warm `dynrl run`, --version, "
                             "--help, each timed as a process.")] = False,
) -> None:
    """Agent steps per second of the batch engine and of the straightforward loop.

    Both run the same workload (PD on the paper room, the change in the middle, the same
    seeds and episodes) one after the other in this process, on one core; the ratio is
    the engine's speed-up. They also report mean steps per episode, which must agree.

    With --vector: the same for the Gymnasium vector env (2000 steps of --runs envs).

    Example:

        dynrl bench --runs 31 --episodes 20 --repeat 3
    """
    import json

    if vector:
        from dynrl_cli.bench_vector import print_vector_bench

        print_vector_bench(runs, repeat, json_out)
        return

    if whole_process or cold_start:
        from dynrl_cli.bench_process import report_process

        report_process(whole_process, cold_start, reference_runs, json_out)
        return
    from dynrl_cli.bench import run_bench
    from dynrl_cli.bench import scaling as run_scaling
    from dynrl_cli.experiment.engine import WorldSpec
    from dynrl_cli.world.layout import load_layout

    world = WorldSpec(load_layout(Path(__file__).parent / "layouts" / "paper.yaml"))
    pairs = []
    for i in range(repeat):
        pairs.append(run_bench(world, runs, episodes, reference_runs))
        if repeat > 1 and not json_out:
            p = pairs[-1]
            typer.echo(f"pair {i + 1}/{repeat}: engine {p.engine_rate:,.0f} steps/s, reference "
                       f"{p.reference_rate:,.0f} steps/s, ratio {p.ratio:.1f}", err=True)
    ratios = [p.ratio for p in pairs]
    res = sorted(pairs, key=lambda p: p.ratio)[(repeat - 1) // 2]  # the median pair
    rows = run_scaling(world, [31, 62, 124, 248], episodes) if scaling else []
    if json_out:
        typer.echo(json.dumps({**res.as_dict(), "ratios": ratios, "scaling": rows}, indent=2))
        return
    ref_n = reference_runs or runs
    typer.echo(f"workload: {runs} runs x {episodes} episodes, PD, paper room "
               f"(reference on {ref_n} runs)")
    typer.echo(f"engine     {res.engine_rate:>12,.0f} agent steps/s  "
               f"({res.engine_steps:,} steps in {res.engine_s:.2f} s)")
    typer.echo(f"reference  {res.reference_rate:>12,.0f} agent steps/s  "
               f"({res.reference_steps:,} steps in {res.reference_s:.2f} s)")
    typer.echo(f"ratio      {res.ratio:>12.1f} x" + (
        f"  (median of {repeat} pairs: {', '.join(f'{r:.1f}' for r in ratios)})"
        if repeat > 1 else ""))
    typer.echo(f"mean steps/episode: engine {res.engine_mean_steps:.1f}, reference "
               f"{res.reference_mean_steps:.1f} (difference {res.mean_diff_se:.2f} standard "
               f"errors; {res.identical_runs} of {ref_n} runs identical episode by episode)")
    typer.echo(f"peak memory {res.peak_rss_mb:.0f} MB (whole process); warm-up {res.warmup_s:.1f} s")
    for r in rows:
        typer.echo(f"scaling: {r['runs']:>4} runs  {r['steps']:>11,} steps  {r['seconds']:7.2f} s  "
                   f"{r['us_per_step']:.3f} us/step  {r['s_per_run']:.3f} s/run")


from dynrl_cli.commands_sweep import sweep as _sweep  # noqa: E402

app.command(name="sweep")(_sweep)

from dynrl_cli.commands_plot import plot as _plot  # noqa: E402

app.command(name="plot")(_plot)

from dynrl_cli.commands_misc import config_app  # noqa: E402
from dynrl_cli.commands_misc import layout as _layout  # noqa: E402

app.add_typer(config_app, name="config")
app.command(name="layout")(_layout)

from dynrl_cli.commands_findings import findings as _findings  # noqa: E402

app.command(name="findings")(_findings)

from dynrl_cli.commands_compile import compile_ as _compile  # noqa: E402

app.command(name="compile")(_compile)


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
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted; finished runs are saved, run the same command to resume",
                   err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()

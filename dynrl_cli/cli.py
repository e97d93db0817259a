"""The ``dynrl`` command line: thin wiring over the library; no numerics here.

User errors (bad config, missing file, refused output folder) print one clear message
to stderr and exit with status 1, never a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer

from dynrl_cli import __version__

app = typer.Typer(
    name="dynrl",
    help="Reinforcement learning in environments that change while the agent learns.\n\n"
         "Example: dynrl run --config configs/pd.yaml --set episodes=300",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)

SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a config key (dotted path; value parsed as YAML), e.g. --set seeds=[0,1].")]


def fail(msg: str) -> NoReturn:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(1)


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
        "--out", "-o", help="Results folder (default: results/<name>-<config hash>).")] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace results of a different config in --out.")] = False,
) -> None:
    """Run one experiment: every seed of a config; write the per-episode table.

    Writes DIR/config.yaml (the resolved config and the package version) and one Parquet
    file per seed under DIR/runs/; seeds already complete in DIR are skipped.

    Example:

        dynrl run --config configs/pd.yaml --set episodes=300 --set change.start_episode=100
    """
    from dynrl_cli.config import ConfigError, load_run_config
    from dynrl_cli.experiment import runner, store
    from dynrl_cli.experiment.summary import format_summary, summarize
    from dynrl_cli.progress import EpisodeProgress
    from dynrl_cli.world.layout import LayoutError

    try:
        cfg, base = load_run_config(config, set_ or [])
        prep = runner.prepare(cfg, base)
    except (ConfigError, LayoutError) as exc:
        fail(str(exc))
    out = out or Path("results") / f"{cfg.name}-{prep.hash}"
    saved = {"dynrl_version": __version__, "config_hash": prep.hash, "config": prep.resolved()}
    try:
        store.check_results_dir(out, saved, force)
    except store.ResultsDirError as exc:
        fail(str(exc))
    old = store.read_config(out)
    if force and old is not None and not store.same_config(old, saved):
        store.clear_results(out)
    out.mkdir(parents=True, exist_ok=True)
    store.write_yaml(saved, out / store.CONFIG)
    done = store.completed_keys(out)
    todo = [r for r in prep.runs() if r.key not in done]
    if len(todo) < len(cfg.seeds):
        typer.echo(f"{len(cfg.seeds) - len(todo)} of {len(cfg.seeds)} runs already in {out}",
                   err=True)

    def on_result(r: runner.PreparedRun, res: Any) -> None:
        runner.write_result(out, res, r.config_hash, r.columns)

    total_eps = sum(r.spec.episodes for r in todo)
    with EpisodeProgress(total_eps, len(todo), label=cfg.name, quiet=quiet) as bar:
        runner.execute(todo, on_result, on_progress=bar.update)
    table = store.read_results(out)
    typer.echo(format_summary(summarize(table)))
    if bar.steps:
        dt = max(1e-9, __import__("time").perf_counter() - bar.t0)
        typer.echo(f"{bar.steps:,} agent steps in {dt:.1f} s ({bar.steps / dt:,.0f}/s); "
                   f"results in {out}")
    else:
        typer.echo(f"results in {out}")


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

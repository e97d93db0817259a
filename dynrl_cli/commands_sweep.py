"""``dynrl sweep``: a grid of config values times seeds, run locally or on Dask, one table.

Registered on the app in :mod:`dynrl_cli.cli`. Thin wiring: the work is in
:func:`dynrl_cli.api.sweep_to_dir` (the Python API's sweep), the printing in
:mod:`dynrl_cli.cli_output`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, NoReturn

import typer

SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a key of the base config (dotted path; value parsed as YAML), "
         "e.g. --set episodes=300 or --set seeds=[0,1]. Keys in the grid cannot be set.")]


def fail(msg: str) -> NoReturn:
    from dynrl_cli.cli_errors import fail as _fail

    _fail(msg)


def sweep(
    config: Annotated[Path, typer.Option("--config", "-c", help="Sweep YAML file.")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Results folder (default: results/<sweep name>).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", min=1,
        help="Worker processes (default: the number of CPUs; 1 runs in this process). "
             "With --scheduler: parallel slots to plan tasks for (default: the cluster's threads).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", metavar="ADDRESS",
        help="Run on a Dask cluster, e.g. tcp://10.0.0.5:8786 (needs the 'dask' extra, and a "
             "results folder all workers can see).")] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace results of a different config in --out.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Run a sweep: every point of a grid of config values, times every seed.

    A sweep file names a base run config (relative to the sweep file) and the
    keys to vary, e.g. base: pd.yaml, grid: {agent.method: [QL, PD],
    change.start_episode: [50, 500, 1500]}, seeds: [0, 1, 2]. See docs/sweep.md.

    Writes one table for the whole sweep: DIR/config.yaml (the sweep, its
    resolved base, the package version), one Parquet file per run under
    DIR/runs/ (with a column per swept key) and DIR/manifest.jsonl. Runs
    already complete in DIR are skipped: the same command resumes a stopped
    or killed sweep.

    Example:

        dynrl sweep --config configs/paper.yaml --workers 8 --set episodes=1000
    """
    from dynrl_cli import cli_errors
    from dynrl_cli.api import RunInterrupted, sweep_to_dir
    from dynrl_cli.cli_output import sweep_summary
    from dynrl_cli.config import ConfigError
    from dynrl_cli.experiment import lock, parallel, store
    from dynrl_cli.world.layout import LayoutError

    try:
        with cli_errors.sigterm_as_interrupt():
            outcome = sweep_to_dir(config, out=out, workers=workers, scheduler=scheduler,
                                   overrides=set_ or [], force=force, quiet=quiet,
                                   echo=lambda m: typer.echo(m, err=True))
    except (ConfigError, LayoutError, store.ResultsDirError, store.ResultsReadError,
            parallel.SweepError, lock.LockedError) as exc:
        fail(str(exc))
    except OSError as exc:
        fail(cli_errors.os_error(exc, "write" if out is not None and out.is_dir() else "create"))
    except RunInterrupted as exc:
        cli_errors.interrupted(cli_errors.Terminated() if exc.terminated else exc, exc.saved)
    sweep_summary(outcome, json_out)


"""``dynrl sweep``: a grid of config values times seeds, run locally or on Dask, one table.

Registered on the app in :mod:`dynrl_cli.cli`. Thin wiring: the work is in
:func:`dynrl_cli.api.sweep_to_dir` (the Python API's sweep), the printing in
:mod:`dynrl_cli.cli.output`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dynrl_cli.cli.common import (
    ConfigArg,
    ConfigOpt,
    ForceOpt,
    JsonOpt,
    QuietOpt,
    config_arg,
    echo_err,
    library_call,
)

BaseSetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a key of the base config (dotted path; value parsed as YAML), "
         "e.g. --set episodes=300 or --set seeds=[0,1]. Keys in the grid cannot be set.")]


def sweep(
    config: ConfigArg = None,
    out: Annotated[str | None, typer.Option(
        "--out", "-o", metavar="DIR", help="Results folder (default: results/<sweep name>).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", min=1,
        help="Worker processes (default: the number of CPUs; 1 runs in this process). "
             "With --scheduler: parallel slots to plan tasks for (default: the cluster's threads).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", metavar="ADDRESS",
        help="Run on a Dask cluster, e.g. tcp://10.0.0.5:8786 (needs the 'dask' extra, and a "
             "results folder all workers can see).")] = None,
    set_: BaseSetOpt = None,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
    config_opt: ConfigOpt = None,
) -> None:
    """Run a sweep: every point of a grid of config values, times every seed.

    CONFIG is a sweep file, or the name of one that ships with dynrl (paper,
    no_change, sensitivity, ...). A sweep file names a base run config (relative to the sweep file) and the
    keys to vary, e.g. base: pd.yaml, grid: {agent.method: [QL, PD],
    change.start_episode: [50, 500, 1500]}, seeds: [0, 1, 2]. See docs/sweep.md.

    Writes one table for the whole sweep: DIR/config.yaml (the sweep, its
    resolved base, the package version), one Parquet file per run under
    DIR/runs/ (with a column per swept key) and DIR/manifest.jsonl. Runs
    already complete in DIR are skipped: the same command resumes a stopped
    or killed sweep.

    Example:

        dynrl sweep paper --workers 8 --set episodes=1000
    """
    from dynrl_cli.api import sweep_to_dir
    from dynrl_cli.cli.output import sweep_summary

    given = config_arg(config, config_opt)
    outcome = library_call(lambda: sweep_to_dir(given, out=out, workers=workers, scheduler=scheduler,
                                                overrides=set_ or [], force=force, quiet=quiet,
                                                echo=echo_err), Path(out) if out else None)
    sweep_summary(outcome, json_out)

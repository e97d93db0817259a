"""``dynrl run``: every seed of one config (or every run of a sweep) into a results folder."""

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
    SetOpt,
    config_arg,
    echo_err,
    library_call,
)


def run(
    config: ConfigArg = None,
    out: Annotated[str | None, typer.Option(
        "--out", "-o", metavar="DIR",
        help="Results folder (default: results/NAME-HASH, from the config name and hash).")] = None,
    set_: SetOpt = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", min=1,
        help="For a sweep: worker processes (default: the number of CPUs; 1 runs in this process).")] = None,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
    config_opt: ConfigOpt = None,
) -> None:
    """Run one experiment: every seed of a config; write the per-episode table.

    CONFIG is a run config, or a sweep (then every run of its grid, as dynrl sweep
    does, into results/NAME-HASH by default), given as a file or by the name of one
    that ships with dynrl: quick (QL and PD, 10 seeds, 800 episodes, about a
    minute), paper (the paper's 120 runs), pd, ql, no_change, ...

    Writes DIR/config.yaml (the resolved config and the package version), one Parquet
    file per seed under DIR/runs/ (with the resolved config in its metadata) and
    DIR/manifest.jsonl; seeds already complete in DIR are skipped.

    Example:

        dynrl run quick

        dynrl run my.yaml --set episodes=300 --set change.start_episode=100
    """
    from dynrl_cli import packaged
    from dynrl_cli.config import is_sweep

    given = config_arg(config, config_opt)
    path = packaged.find(given)
    if path.is_file() and is_sweep(path):
        from dynrl_cli.api import sweep_to_dir
        from dynrl_cli.cli.output import sweep_summary

        sweep_outcome = library_call(
            lambda: sweep_to_dir(path, out=out, workers=workers, overrides=set_ or [], force=force,
                                 quiet=quiet, echo=echo_err, default_out="hash"), Path(out) if out else None)
        sweep_summary(sweep_outcome, json_out)
        return
    from dynrl_cli.api import run_to_dir
    from dynrl_cli.cli.output import run_summary

    outcome = library_call(lambda: run_to_dir(given, overrides=set_ or [], out=out, force=force,
                                              quiet=quiet, echo=echo_err), Path(out) if out else None)
    run_summary(outcome, json_out)

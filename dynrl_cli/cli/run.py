"""``dynrl run``: every seed of one config into a results folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dynrl_cli.cli.common import ForceOpt, JsonOpt, QuietOpt, SetOpt, echo_err, library_call


def run(
    config: Annotated[Path, typer.Option("--config", "-c", help="Run config YAML file.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", metavar="DIR",
        help="Results folder (default: results/NAME-HASH, from the config name and hash).")] = None,
    set_: SetOpt = None,
    quiet: QuietOpt = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Run one experiment: every seed of a config; write the per-episode table.

    Writes DIR/config.yaml (the resolved config and the package version), one Parquet
    file per seed under DIR/runs/ (with the resolved config in its metadata) and
    DIR/manifest.jsonl; seeds already complete in DIR are skipped.

    Example:

        dynrl run --config configs/pd.yaml --set episodes=300 --set change.start_episode=100
    """
    from dynrl_cli.api import run_to_dir
    from dynrl_cli.cli.output import run_summary

    outcome = library_call(lambda: run_to_dir(config, overrides=set_ or [], out=out, force=force,
                                              quiet=quiet, echo=echo_err), Path(out) if out else None)
    run_summary(outcome, json_out)

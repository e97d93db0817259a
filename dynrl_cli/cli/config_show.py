"""``dynrl config show``: look at a resolved config before running it.

Registered on the app in :mod:`dynrl_cli.cli` (as the ``config`` group).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dynrl_cli.cli.common import SetOpt, fail, warn

config_app = typer.Typer(
    name="config",
    help="Inspect run configs.\n\n"
         "Example: dynrl config show configs/pd.yaml --set agent.tau=0.2",
    no_args_is_help=True,
)


@config_app.command("show")
def show(
    file: Annotated[Path, typer.Argument(metavar="FILE", help="Run config YAML file.", show_default=False)],
    set_: SetOpt = None,
) -> None:
    """Print the resolved config as YAML: the file, every --set, the defaults.

    The output is a complete run config (every key, defaults filled in)
    that `dynrl run --config` accepts; the layout path stays as written,
    relative to the config file's folder. Nothing is run.

    Example:

        dynrl config show configs/pd.yaml --set episodes=300
    """
    import yaml

    from dynrl_cli.api import load_config
    from dynrl_cli.config import ConfigError, config_warnings

    class _Dumper(yaml.SafeDumper):
        """Block-style sections, flow-style lists (``seeds: [0, 1, 2]``)."""

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))

    try:
        cfg, _ = load_config(file, set_ or [])
    except ConfigError as exc:
        fail(str(exc))
    for w in config_warnings(cfg):
        warn(w)
    typer.echo(yaml.dump(cfg.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False), nl=False)

"""``dynrl config show``: look at a resolved config before running it.

Registered on the app in :mod:`dynrl_cli.cli` (as the ``config`` group).
"""

from __future__ import annotations

import typer

from dynrl_cli.cli.common import ConfigArg, ConfigOpt, SetOpt, config_arg, fail, warn

config_app = typer.Typer(
    name="config",
    help="Inspect run configs.\n\n"
         "Example: dynrl config show pd --set agent.tau=0.2",
    no_args_is_help=True,
)


@config_app.command("show")
def show(
    file: ConfigArg = None,
    set_: SetOpt = None,
    config_opt: ConfigOpt = None,
) -> None:
    """Print the resolved config as YAML: the file, every --set, the defaults.

    The output is a complete run config (every key, defaults filled in)
    that `dynrl run` accepts; the layout path stays as written,
    relative to the config file's folder. Nothing is run.

    Example:

        dynrl config show pd --set episodes=300
    """
    import yaml

    from dynrl_cli.api import load_config
    from dynrl_cli.config import ConfigError, config_warnings

    class _Dumper(yaml.SafeDumper):
        """Block-style sections, flow-style lists (``seeds: [0, 1, 2]``)."""

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))

    try:
        cfg, _ = load_config(config_arg(file, config_opt), set_ or [])
    except ConfigError as exc:
        fail(str(exc))
    for w in config_warnings(cfg):
        warn(w)
    typer.echo(yaml.dump(cfg.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False), nl=False)


@config_app.command("list")
def list_() -> None:
    """List the configs, sweeps and layouts that ship with dynrl, by the name that finds them.

    Any command that takes a config (run, sweep, config show, animate) or a layout
    (layout, world.layout in a config) accepts these names as well as paths.

    Example:

        dynrl config list
    """
    from dynrl_cli import packaged
    from dynrl_cli.config import is_sweep

    for name in packaged.names():
        p = packaged.find(name)
        kind = "sweep" if is_sweep(p) else "run config"
        typer.echo(f"{name:<22} {kind:<11} {p.relative_to(packaged.CONFIGS).as_posix()}")
    for name in packaged.names(layout=True):
        typer.echo(f"{name:<22} {'layout':<11} layouts/{name}.yaml")

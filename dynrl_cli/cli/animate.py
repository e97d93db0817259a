"""``dynrl animate``: a GIF or MP4 of one run, the wall and the agent's paths as the episodes pass."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dynrl_cli.cli.common import SetOpt, fail


def animate(
    source: Annotated[str, typer.Argument(
        metavar="RESULTS_OR_CONFIG", show_default=False,
        help="A results folder (its first run, or --seed), or a run config file or name (e.g. pd).")],
    out: Annotated[Path, typer.Option(
        "--out", "-o", help="The file to write: .gif, or .mp4 when ffmpeg is on the PATH.")] = Path("dynrl.gif"),
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="The run's seed (default: the first).")] = None,
    frames: Annotated[int, typer.Option("--frames", min=2, max=2000,
                                        help="About how many episodes to show (a third within the change).")] = 40,
    fps: Annotated[float, typer.Option("--fps", min=0.5, max=60, help="Frames per second.")] = 4.0,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Animate one run: the wall where it is in each shown episode, the agent's greedy path
    (argmax of its Q-values after that episode, no heading noise) and one behaviour
    episode (drawn from its Boltzmann policy with the run's heading noise).

    The run is computed again in memory with its Q-table kept at each shown episode;
    for a results folder it is the stored run (the recomputed steps are checked
    against the stored ones).

    Example:

        dynrl animate pd --set episodes=400 --set change.start_episode=150 --out pd.gif

        dynrl animate results/pd-3e2fa9501fdb --seed 3 --frames 60 --out run3.mp4
    """
    from dynrl_cli.animate import AnimateError
    from dynrl_cli.animate import animate as make
    from dynrl_cli.cli.output import say
    from dynrl_cli.config import ConfigError
    from dynrl_cli.world.layout import LayoutError

    bar = None
    if not quiet:
        import sys

        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        bar = Progress(TextColumn("frames"), BarColumn(bar_width=20), MofNCompleteColumn(), TimeElapsedColumn(),
                       TextColumn("elapsed"), console=Console(file=sys.stderr), transient=True)
        task = bar.add_task("frames", total=None)
        bar.start()
        say("running the run, then drawing its frames...", err=True)

    def on_frame(done: int, total: int) -> None:
        if bar is not None:
            bar.update(task, completed=done, total=total)

    try:
        anim = make(source, out, seed=seed, frames=frames, fps=fps, overrides=set_ or [], on_frame=on_frame)
    except (AnimateError, ConfigError, LayoutError) as exc:
        fail(str(exc).replace("out ", "--out ", 1) if str(exc).startswith("out ") else str(exc))
    except OSError as exc:
        fail(f"cannot write {out}: {exc.strerror or exc}")
    finally:
        if bar is not None:
            bar.stop()
    if anim.stored_check:
        say(f"note: {anim.stored_check}", err=True)
    say(f"{anim.frames} frames (episodes {anim.episodes[0]} to {anim.episodes[-1]}; wall end x from "
        f"{min(anim.wall_x):.0f} to {max(anim.wall_x):.0f} mm) of {anim.config_name} seed {anim.seed} "
        f"in {anim.out}")

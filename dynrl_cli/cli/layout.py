"""``dynrl layout``: look at a room before running it.

Registered on the app in :mod:`dynrl_cli.cli`. Thin wiring over :mod:`dynrl_cli.world.layout`
and :mod:`dynrl_cli.world.geometry`; user errors print one message per problem to stderr
and exit with status 1.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from dynrl_cli.cli.common import fail, file_problem, warn

if TYPE_CHECKING:
    from dynrl_cli.world.layout import GoalArea, Layout

def layout(
    file: Annotated[Path, typer.Argument(
        metavar="FILE", help="Layout YAML file, or the name of one that ships with dynrl (e.g. paper).",
        show_default=False)],
    out_text: Annotated[str | None, typer.Option(
        "--out", "-o", metavar="PNG", help="Also draw the room to this PNG file.")] = None,
    radius: Annotated[float, typer.Option(
        "--radius", metavar="MM", help="Agent radius in mm, in (0, 100] (the config's world.agent_radius_mm).")
    ] = 25.0,
    start: Annotated[int, typer.Option(
        "--start", metavar="EPISODE", help="t_ES for the printed closure episode, >= 0 "
        "(the config's change.start_episode).")] = 1500,
    duration: Annotated[int, typer.Option(
        "--duration", metavar="EPISODES", help="Length of the gradual change, >= 0 "
        "(the config's change.duration_episodes).")] = 175,
) -> None:
    """Validate a room and print its shortest paths before and after the change.

    Checks what a run checks before it starts: the schema, the start point
    clear of every wall at every stage of the change, a goal area that can
    hold the agent, and a path from start to goal both before and after the
    change. Path lengths are those of the agent centre on a 2.5 mm grid (at
    most about 2.6% long in the open).

    Also prints each change kind's closure: the first episode whose shortest
    path differs from the pre-change one (when the change takes effect for
    the agent, and when the oracle with detector.oracle_at closure resets),
    as an offset from t_ES and as an episode for --start and --duration.

    With --out, draws the room: walls, the changing wall at its final
    position (the part the change adds dashed, a tick at its initial free
    end), the start with the agent's disc, the goal area and the state grid.

    Example:

        dynrl layout paper --out room.png
    """
    from dynrl_cli import packaged

    file = packaged.find(file, layout=True)
    from dynrl_cli.world.geometry import shortest_path_length
    from dynrl_cli.world.layout import LayoutError, load_layout
    from dynrl_cli.world.validate import validate_layout

    out = None if out_text is None else Path(out_text)
    if out_text is not None:
        problem = file_problem(out_text, "room.png")
        if problem:
            fail(f"--out {out_text}: {problem}")
    if not 0.0 < radius <= 100.0:
        fail(f"--radius {radius}: must be in (0, 100] mm")
    if start < 0 or duration < 0:
        fail(f"--start {start} / --duration {duration}: episodes must be >= 0")
    if out is not None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        kinds = FigureCanvasAgg.get_supported_filetypes()
        if out.suffix.lstrip(".").lower() not in kinds:
            fail(f"--out {out}: needs a picture file name ending in .png (or .{', .'.join(sorted(kinds))})")
    try:
        lay = load_layout(file)
        validate_layout(lay, radius, where=str(file))
    except LayoutError as exc:
        fail(str(exc) + _run_config_hint(file))
    from dynrl_cli.world.layout import layout_warnings

    for warning in layout_warnings(lay, str(file)):
        warn(warning)
    before = shortest_path_length(lay, 0.0, radius)
    after = shortest_path_length(lay, 1.0, radius)
    cw = lay.changing_wall
    w, h = lay.room.width, lay.room.height
    typer.echo(f"{file}: layout {lay.name!r} is valid for an agent of radius {radius:g} mm")
    typer.echo(f"room {w:g} x {h:g} mm, {lay.grid.nx} x {lay.grid.ny} states, "
               f"{len(lay.walls)} fixed internal wall(s)")
    typer.echo(f"start {_pt(lay.start)}; goal {_area(lay.goal)}")
    if lay.goal_after is not None:
        typer.echo(f"goal_after (for change.kind goal) {_area(lay.goal_after)}")
    typer.echo(f"changing wall from {_pt(cw.fixed_end)}: free end {_pt(cw.free_end)} -> "
               f"{_pt(cw.final_free_end)}")
    typer.echo(f"shortest path before the change: {before:.0f} mm")
    ratio = f" ({after / before:.2f} x)" if before > 0 else ""
    typer.echo(f"shortest path after the change:  {after:.0f} mm{ratio}")
    if after <= before * 1.01:
        typer.echo("note: the change does not lengthen the shortest path; "
                   "the agent need not adapt its route", err=True)
    _print_closure(lay, radius, start, duration)
    if out is not None:
        try:
            draw_layout(lay, radius, out, f"{lay.name}: shortest path {before:.0f} -> {after:.0f} mm")
        except OSError as exc:
            fail(f"cannot write {out}: {exc.strerror or exc}")
        typer.echo(f"drawing in {out}")


def _print_closure(lay: Layout, radius: float, start: int, duration: int) -> None:
    """The closure line of :func:`layout`, one entry per change kind."""
    from dynrl_cli.world.closure import closure_offset, path_length

    parts = []
    for kind in ("extend", "abrupt", "retract", "goal"):
        if kind == "goal" and lay.goal_after is None:
            continue
        off = closure_offset(lay, kind, duration, radius)
        parts.append(f"{kind} never" if off is None
                     else f"{kind} t_ES + {off} (episode {start + off})")
    typer.echo(f"closure (first episode whose shortest path differs; t_ES = {start}, "
               f"{duration}-episode change): " + "; ".join(parts))
    off = closure_offset(lay, "extend", duration, radius)
    if off is not None:
        prog = off / duration if duration > 0 else 1.0
        seg = lay.changing_segment(prog)
        typer.echo(f"extend closure: wall free end at ({seg[2]:.1f}, {seg[3]:.1f}) mm, shortest "
                   f"path {path_length(lay, prog, radius):.0f} mm there "
                   f"({path_length(lay, (off - 1) / duration if duration > 0 else 0.0, radius):.0f}"
                   " mm the episode before)")


def _run_config_hint(file: Path) -> str:
    """A second line when ``file`` is a run config given where a layout belongs."""
    from dynrl_cli.yamlio import YamlError, read_yaml_file

    try:
        data = read_yaml_file(file)
    except YamlError:
        return ""
    if isinstance(data, dict) and {"world", "agent", "episodes", "seeds"} & set(data):
        return (f"\n{file} looks like a run config, not a layout: its room is the file named by "
                "world.layout (see dynrl config show)")
    return ""


def _pt(p: tuple[float, float]) -> str:
    return f"({p[0]:g}, {p[1]:g})"


def _area(g: GoalArea) -> str:
    return f"x in [{g.x_min:g}, {g.x_max:g}], y in [{g.y_min:g}, {g.y_max:g}]"


def draw_layout(lay: Layout, radius: float, path: Path, title: str) -> None:
    """Draw ``lay`` (wall before and after its change, the agent at the start) to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from dynrl_cli.analysis.figures import plot_layout

    fig = Figure(figsize=(5.5, 5.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plot_layout(lay, ax, progress=1.0, ghost_progress=0.0, title=title)
    ax.add_patch(Circle(lay.start, radius, facecolor="none", edgecolor="0.3", linestyle=":",
                        linewidth=1.0, zorder=5))
    fig.tight_layout()
    from dynrl_cli.experiment.store import atomic_write

    fmt = path.suffix.lower().lstrip(".")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format=fmt))

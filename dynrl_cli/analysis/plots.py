"""Plot functions ``plot_*(data, ax=None, ...) -> Axes``: they take data (curves, a layout,
a Q-table) and an optional axes and return it. Nothing here saves a file, simulates or
touches the global rcParams; a new axes lives on a pyplot-free ``Figure``.

One shared style, readable in black and white: curves differ by line style and marker as
well as colour (Okabe-Ito palette); walls are black, the changing wall thick and dark red,
the part it moved dashed in white.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from dynrl_cli.analysis.classify import Phases
from dynrl_cli.world.layout import Layout

#: Curve styles in order: colour, line style and marker all differ.
STYLES: tuple[dict[str, Any], ...] = (
    {"color": "#000000", "linestyle": "-", "marker": "o"},
    {"color": "#D55E00", "linestyle": "--", "marker": "s"},
    {"color": "#0072B2", "linestyle": "-.", "marker": "^"},
    {"color": "#009E73", "linestyle": ":", "marker": "D"},
    {"color": "#CC79A7", "linestyle": (0, (5, 1, 1, 1, 1, 1)), "marker": "v"},
    {"color": "#E69F00", "linestyle": (0, (1, 1)), "marker": "P"},
)
WALL: dict[str, Any] = {"color": "black", "linewidth": 3.0, "solid_capstyle": "butt"}
CHANGING_WALL: dict[str, Any] = {"color": "#7f0000", "linewidth": 5.0, "solid_capstyle": "butt"}
REF_LINE: tuple[dict[str, Any], ...] = ({"color": "0.35", "linestyle": (0, (1, 2)), "linewidth": 1.2},
            {"color": "0.35", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.2},
            {"color": "#CC79A7", "linestyle": (0, (8, 3)), "linewidth": 1.6})


def style(i: int) -> dict[str, Any]:
    """The i-th curve style (cycling)."""
    return dict(STYLES[i % len(STYLES)])


def new_axes(ax: Axes | None, figsize: tuple[float, float] = (7.0, 4.2)) -> Axes:
    """``ax`` itself, or the axes of a new (pyplot-free) figure."""
    if ax is not None:
        return ax
    return Figure(figsize=figsize, layout="constrained").add_subplot()


@dataclass(frozen=True)
class Curve:
    """One curve to draw: y over x, an optional band and change window (t_ES, t_EE)."""

    label: str
    x: np.ndarray
    y: np.ndarray
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    window: tuple[float, float] | None = None
    closure: float | None = None
    """The closure episode (the first whose shortest path differs), marked by a thin
    vertical line with a small triangle at the top."""
    drawstyle: str = "default"
    """Matplotlib's drawstyle: ``steps-post`` for binned values (x = the bins' left edges)."""


#: The closure marker's style (a dotted line in the curve's colour, a triangle on top).
CLOSURE_LINE: dict[str, Any] = {"linestyle": (0, (1, 1)), "linewidth": 1.1, "alpha": 0.9}


def plot_curves(curves: Sequence[Curve], ax: Axes | None = None, *, ylabel: str = "",
                xlabel: str = "episode", title: str | None = None, log_y: bool = False,
                refs: Sequence[tuple[str, float]] = (), legend_title: str | None = None,
                markers: bool = True) -> Axes:
    """Curves with shaded bands, change windows and horizontal reference lines.

    Args:
        curves: drawn in order with :func:`style`; a curve's change window is shaded and
            its start and end marked with vertical lines in the curve's style.
        refs: (label, y) horizontal reference lines (e.g. optimal steps).
        markers: draw the style's markers (a few per curve) besides its line style.
    """
    ax = new_axes(ax)
    k = max(1, len(curves))
    for i, c in enumerate(curves):
        st = style(i)
        if not markers:
            st.pop("marker")
        every = max(1, len(c.x) // 8)
        # stagger the markers so that overlapping curves stay apart in black and white
        ax.plot(c.x, c.y, label=c.label, linewidth=1.3, markevery=(i * every // k, every),
                markersize=5, markerfacecolor="white", drawstyle=c.drawstyle, **st)
        if c.lo is not None and c.hi is not None:
            ax.fill_between(c.x, c.lo, c.hi, color=st["color"], alpha=0.18, linewidth=0)
        if c.window is not None:
            s, e = c.window
            ax.axvspan(s, e, color="0.5", alpha=0.10, linewidth=0)
            for v in (s, e):
                ax.axvline(v, color=st["color"], linestyle=st["linestyle"], linewidth=0.8, alpha=0.8)
        if c.closure is not None and np.isfinite(c.closure):
            ax.axvline(c.closure, color=st["color"], **CLOSURE_LINE)
            ax.plot([c.closure], [1.0], marker="v", color=st["color"], markersize=7, clip_on=False,
                    transform=ax.get_xaxis_transform(), linestyle="none", zorder=8)
    for j, (label, y) in enumerate(refs):
        ax.axhline(y, label=label, **REF_LINE[j % len(REF_LINE)])
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if any(c.closure is not None and np.isfinite(c.closure) for c in curves):
        ax.plot([], [], color="0.3", marker="v", label="closure (first episode the path is longer)",
                **CLOSURE_LINE)
    if curves or refs:
        ax.legend(fontsize=8, title=legend_title, title_fontsize=8, framealpha=0.9)
    ax.grid(True, color="0.9", linewidth=0.6)
    return ax


def plot_phases(phases: Phases, ax: Axes, *, end: float | None = None) -> Axes:
    """Mark the three learning phases on an axes over episodes: boundaries and labels.

    Args:
        end: last episode to label (default: the reference curve's length).
    """
    last = float(end if end is not None else phases.length)
    bounds = [0.0, phases.metaphase_start, phases.anaphase_start, max(last, phases.length)]
    for b in bounds[1:3]:
        if np.isfinite(b):
            ax.axvline(b, color="0.3", linestyle=(0, (2, 2)), linewidth=1.0)
    for name, lo, hi in zip(("(i) prophase", "(ii) metaphase", "(iii) anaphase"), bounds[:-1],
                            bounds[1:], strict=True):
        if np.isfinite(lo) and lo < bounds[-1]:
            mid = (lo + min(hi, bounds[-1])) / 2
            ax.text(mid, 0.02, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=8, color="0.2", rotation=90 if min(hi, bounds[-1]) - lo < 0.12 * bounds[-1] else 0,
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1})
    return ax


def _room(layout: Layout, ax: Axes, grid: bool = True, goal_moved: bool = False) -> None:
    """Grid, fixed walls, start and goal area (the moved one, ``goal_after``, if
    ``goal_moved``), drawn by :func:`dynrl_cli.world.render.draw_room` (the same drawing
    ``env.render`` rasterises) in the figures' style."""
    from dynrl_cli.world.render import draw_room

    w, h = layout.room.width, layout.room.height
    g = layout.goal_after if goal_moved and layout.goal_after is not None else layout.goal
    draw_room(ax, layout, goal=g, grid=grid, start=True, styles={
        "grid": {"colors": "0.88", "linewidths": 0.5, "zorder": 0},
        "goal": {"facecolor": "0.85", "edgecolor": "black", "hatch": "///", "linewidth": 0.8,
                 "zorder": 1, "label": "goal area"},
        "wall": {"zorder": 3, **WALL},
        "start": {"marker": "*", "markersize": 14, "color": "black", "markerfacecolor": "white",
                  "linestyle": "none", "zorder": 6, "label": "start"},
    })
    ax.set_xlim(-5, w + 5)
    ax.set_ylim(-5, h + 5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")


def plot_layout(layout: Layout, ax: Axes | None = None, *, progress: float = 0.0,
                ghost_progress: float | None = None,
                trajectories: Sequence[tuple[str, np.ndarray]] = (), title: str | None = None,
                grid: bool = True) -> Axes:
    """The room: state grid, walls, the changing wall at ``progress``, start, goal.

    Args:
        ghost_progress: also draw the changing wall at this progress, dashed.
        trajectories: (label, xy) with xy of shape (N, 2), agent-centre positions in mm.
    """
    ax = new_axes(ax, (5.0, 5.0))
    _room(layout, ax, grid)
    c = layout.changing_segment(progress)
    ax.plot([c[0], c[2]], [c[1], c[3]], zorder=4, label=f"changing wall ({progress:.0%} of its change)",
            **CHANGING_WALL)
    moved: list[Any] = []
    if ghost_progress is not None:
        # the part between the two positions: white dashes over the thick wall
        g = layout.changing_segment(ghost_progress)
        xs, ys = [g[2], c[2]], [g[3], c[3]]
        moved = [ax.plot(xs, ys, zorder=4, **CHANGING_WALL)[0],
                 ax.plot(xs, ys, zorder=4, color="white", linewidth=1.5, linestyle=(0, (3, 2)))[0]]
        ax.plot([g[2]], [g[3]], marker="|", markersize=14, markeredgewidth=2, color="#7f0000", zorder=4)
    for i, (label, xy) in enumerate(trajectories):
        st = style(i)
        ax.plot(xy[:, 0], xy[:, 1], label=label, linewidth=1.4, zorder=5, markevery=max(1, len(xy) // 10),
                markersize=4, markerfacecolor="white", **st)
    if title:
        ax.set_title(title, fontsize=10)
    found, labels = ax.get_legend_handles_labels()
    handles: list[Any] = list(found)
    if moved:
        handles.append(tuple(moved))  # drawn on top of each other in the legend
        labels.append(f"part the change moved (from {ghost_progress:.0%})")
    ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2,
              framealpha=0.9)
    return ax


def count_colorbar(im: Any, axes: Sequence[Axes], top: float, cax: Axes | None = None,
                   label: str = "detections per state") -> Any:
    """The colorbar of :func:`plot_policy`'s detection counts (``im``), beside ``axes``
    (or in ``cax``), showing counts 0..``top`` (the image's scale reaches further, so
    cells stay mid-grey at most)."""
    if cax is not None:
        cb = axes[0].figure.colorbar(im, cax=cax)
    else:
        cb = axes[0].figure.colorbar(im, ax=list(axes), shrink=0.8, pad=0.02)
    cb.set_label(label)
    cb.ax.set_ylim(0, max(float(top), 1e-9))
    return cb


def plot_policy(layout: Layout, q: np.ndarray, counts: np.ndarray, ax: Axes | None = None, *,
                progress: float = 0.0, title: str | None = None, vmax: float | None = None,
                marked: np.ndarray | None = None, goal_moved: bool = False, colorbar: bool = True,
                y_ticks: bool = True) -> Axes:
    """Greedy action per state as arrows over per-state detection counts (grey cells).

    Args:
        q: Q-table, shape (S, A) with S = nx * ny (state = j * nx + i), A actions at
            a * 360/A degrees; states whose Q-values are all equal get no arrow.
        counts: detections per state, shape (S,).
        vmax: count shown darkest (default: the largest count); cells stay mid-grey at
            most so that arrows remain visible.
        marked: bool (S,), states outlined (e.g. the states counted as affected).
        goal_moved: draw the moved goal area (``layout.goal_after``) instead of the first.
        colorbar: give the axes its own colorbar; False when panels share one
            (:func:`count_colorbar`, as the policy figures do).
        y_ticks: label the y axis (False: a panel right of one that does).
    """
    ax = new_axes(ax, (5.6, 5.0))
    nx, ny = layout.grid.nx, layout.grid.ny
    w, h = layout.room.width, layout.room.height
    cnt = np.asarray(counts, dtype=np.float64).reshape(ny, nx)
    top = float(vmax if vmax is not None else cnt.max())
    top = max(top, 1e-9)
    im = ax.imshow(cnt, origin="lower", extent=(0, w, 0, h), cmap="Greys", vmin=0, vmax=top * 1.8,
                   interpolation="nearest", zorder=0)
    if colorbar:
        count_colorbar(im, [ax], top)
    _room(layout, ax, grid=True, goal_moved=goal_moved)
    if not y_ticks:
        ax.set_yticks([])
        ax.set_ylabel("")
    c = layout.changing_segment(progress)
    ax.plot([c[0], c[2]], [c[1], c[3]], zorder=4, **CHANGING_WALL)
    qa = np.asarray(q, dtype=np.float64)
    learned = np.ptp(qa, axis=1) > 0
    best = qa.argmax(axis=1)
    ang = best * (2 * np.pi / qa.shape[1])
    j, i = np.divmod(np.arange(nx * ny), nx)
    cw, ch = layout.cell_size()
    px, py = (i + 0.5) * cw, (j + 0.5) * ch
    ax.quiver(px[learned], py[learned], np.cos(ang[learned]), np.sin(ang[learned]), angles="xy",
              scale_units="xy", scale=1 / (0.7 * min(cw, ch)), pivot="middle", width=0.004,
              color="black", zorder=5)
    if marked is not None:  # the outlines of the marked cells, one collection
        cells = [[(i[s] * cw, j[s] * ch), ((i[s] + 1) * cw, j[s] * ch), ((i[s] + 1) * cw, (j[s] + 1) * ch),
                  (i[s] * cw, (j[s] + 1) * ch)] for s in np.nonzero(np.asarray(marked, dtype=bool))[0]]
        ax.add_collection(PolyCollection(cells, facecolors="none", edgecolors="#0072B2", linewidths=1.0,
                                         linestyles="--", zorder=2))
    if title:
        ax.set_title(title, fontsize=10)
    return ax


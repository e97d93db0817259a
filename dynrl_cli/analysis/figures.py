"""Plot functions ``plot_*(data, ax=None, ...) -> Axes``, and the figures of ``dynrl plot``
built from them (``figure_*`` -> ``Figure``). Nothing here saves a file or touches the
global rcParams; figures are pyplot-free ``Figure`` objects (Agg canvas), the CLI saves.

One shared style, readable in black and white: curves differ by line style and marker as
well as colour (Okabe-Ito palette); walls are black, the changing wall thick and dark red,
the part it moved dashed in white.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis.classify import ClassifyParams, Phases
from dynrl_cli.analysis.report import (
    KINDS,
    Group,
    MetricParams,
    Results,
    Typed,
    condition_text,
    detector_order,
    greedy_trajectory,
    kind_order,
    varying_conditions,
)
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
            {"color": "0.35", "linestyle": (0, (6, 2, 1, 2)), "linewidth": 1.2})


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
                markersize=5, markerfacecolor="white", **st)
        if c.lo is not None and c.hi is not None:
            ax.fill_between(c.x, c.lo, c.hi, color=st["color"], alpha=0.18, linewidth=0)
        if c.window is not None:
            s, e = c.window
            ax.axvspan(s, e, color="0.5", alpha=0.10, linewidth=0)
            for v in (s, e):
                ax.axvline(v, color=st["color"], linestyle=st["linestyle"], linewidth=0.8, alpha=0.8)
    for j, (label, y) in enumerate(refs):
        ax.axhline(y, label=label, **REF_LINE[j % len(REF_LINE)])
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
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
    ``goal_moved``)."""
    w, h = layout.room.width, layout.room.height
    if grid:
        cw, ch = layout.cell_size()
        for i in range(1, layout.grid.nx):
            ax.axvline(i * cw, color="0.88", linewidth=0.5, zorder=0)
        for j in range(1, layout.grid.ny):
            ax.axhline(j * ch, color="0.88", linewidth=0.5, zorder=0)
    g = layout.goal_after if goal_moved and layout.goal_after is not None else layout.goal
    ax.add_patch(Rectangle((g.x_min, g.y_min), g.x_max - g.x_min, g.y_max - g.y_min,
                           facecolor="0.85", edgecolor="black", hatch="///", linewidth=0.8,
                           zorder=1, label="goal area"))
    for x1, y1, x2, y2 in layout.fixed_segments():
        ax.plot([x1, x2], [y1, y2], zorder=3, **WALL)
    ax.plot(*layout.start, marker="*", markersize=14, color="black", markerfacecolor="white",
            linestyle="none", zorder=6, label="start")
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


def plot_policy(layout: Layout, q: np.ndarray, counts: np.ndarray, ax: Axes | None = None, *,
                progress: float = 0.0, title: str | None = None, vmax: float | None = None,
                marked: np.ndarray | None = None, goal_moved: bool = False) -> Axes:
    """Greedy action per state as arrows over per-state detection counts (grey cells).

    Args:
        q: Q-table, shape (S, A) with S = nx * ny (state = j * nx + i), A actions at
            a * 360/A degrees; states whose Q-values are all equal get no arrow.
        counts: detections per state, shape (S,).
        vmax: count shown darkest (default: the largest count); cells stay mid-grey at
            most so that arrows remain visible.
        marked: bool (S,), states outlined (e.g. the states counted as affected).
        goal_moved: draw the moved goal area (``layout.goal_after``) instead of the first.
    """
    ax = new_axes(ax, (5.6, 5.0))
    nx, ny = layout.grid.nx, layout.grid.ny
    w, h = layout.room.width, layout.room.height
    cnt = np.asarray(counts, dtype=np.float64).reshape(ny, nx)
    top = float(vmax if vmax is not None else cnt.max())
    top = max(top, 1e-9)
    im = ax.imshow(cnt, origin="lower", extent=(0, w, 0, h), cmap="Greys", vmin=0, vmax=top * 1.8,
                   interpolation="nearest", zorder=0)
    cb = ax.figure.colorbar(im, ax=ax, shrink=0.8)
    cb.set_label("detections per state")
    cb.ax.set_ylim(0, top)
    _room(layout, ax, grid=True, goal_moved=goal_moved)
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
    if marked is not None:
        for s in np.nonzero(np.asarray(marked, dtype=bool))[0]:
            ax.add_patch(Rectangle((i[s] * cw, j[s] * ch), cw, ch, fill=False, edgecolor="#0072B2",
                                   linewidth=1.0, linestyle="--", zorder=2))
    if title:
        ax.set_title(title, fontsize=10)
    return ax


# --- the figures of dynrl plot ---------------------------------------------------------

def _progress(g: Group, episode: int) -> float:
    from dynrl_cli.world.schedule import progress

    return progress(g.kind, episode, g.start, g.duration, g.hold)


def _snapshot_choice(g: Group, episodes: np.ndarray) -> list[int]:
    """Indices of up to three snapshots: last before the change, first after it, last."""
    eps = [int(e) for e in episodes]
    pick = [i for i, e in enumerate(eps) if e < g.start][-1:] if g.changes else []
    pick += [i for i, e in enumerate(eps) if e >= g.end][:1] if g.changes else []
    pick.append(len(eps) - 1)
    return sorted(set(pick))


def figure_layout(res: Results, groups: Sequence[Group], p: MetricParams) -> Figure:
    """Fig. 1: the room before and after the change, with greedy trajectories of one seed."""
    fig = Figure(figsize=(10.0, 5.2), layout="constrained")
    axes = fig.subplots(1, 2)
    changing = [g for g in groups if g.changes]
    src = max(changing or list(groups),
              key=lambda g: (g.method == "PD", g.detector == "macd", g.kind == "extend", g.start))
    snap = res.snapshot(src.run_keys[0])
    (lb, la), step = res.optimal_mm, res.step_mm
    for ax, after in zip(axes, (False, True), strict=True):
        trajs = []
        if snap is not None:
            eps = snap["episodes"]
            cand = [i for i, e in enumerate(eps) if (e >= src.end if after else e < src.start)]
            if cand and (src.changes or not after):
                k = cand[-1]
                e = int(eps[k])
                xy, ok = greedy_trajectory(res, src, snap["q"][k], e + 1 if after else e, p.greedy_steps)
                how = f"goal in {len(xy) - 1} steps" if ok else f"no goal in {p.greedy_steps} steps"
                trajs.append((f"greedy after ep. {e} ({src.method}, seed {src.seeds[0]}): {how}", xy))
        length = la if after else lb
        which = "after the change (final wall)" if after else "before the change (initial wall)"
        plot_layout(res.layout, ax, progress=1.0 if after else 0.0,
                    ghost_progress=0.0 if after else None, trajectories=trajs,
                    title=f"{which}\nshortest path {length:.0f} mm = {length / step:.1f} steps")
    fig.suptitle(f"room {res.layout.name!r}: {res.layout.grid.nx} x {res.layout.grid.ny} states", fontsize=11)
    return fig


def _curves(groups: Sequence[Group], attr: str, p: MetricParams, window: int,
            label: Callable[[Group], str] = Group.change_label, one_window: bool = False,
            arrays: Sequence[np.ndarray] | None = None) -> list[Curve]:
    """Mean curves with bands; ``one_window``: shade the change window of the first only
    (for curves that share one change); ``arrays``: the (R, T) data of each group instead
    of its attribute ``attr``."""
    out = []
    for i, g in enumerate(groups):
        data = getattr(g, attr) if arrays is None else arrays[i]
        mean, lo, hi = M.curve_band(data, window, p.band_boot, p.level, p.seed)
        x = np.arange(g.episodes)
        shade = g.changes and g.start < g.episodes and not (one_window and i > 0)
        out.append(Curve(label(g), x, mean, lo, hi, (g.start, g.end) if shade else None))
    return out


def _fig(ax: Axes) -> Figure:
    fig = ax.get_figure()
    assert isinstance(fig, Figure)
    return fig


def _title(base: str, groups: Sequence[Group], varying: Sequence[str]) -> str:
    extra = condition_text(groups[0], varying) if groups else ""
    return f"{base} ({extra})" if extra else base


def _refs(res: Results, groups: Sequence[Group]) -> list[tuple[str, float]]:
    """Optimal steps before and after the change of the first changing group (its kind)."""
    kind = next((g.kind for g in groups if g.changes), "extend")
    lb, la = res.optimal_lengths(kind, groups[0].layout_path if groups else None)
    refs = [("optimal before", lb / res.step_mm)]
    if math.isfinite(la):
        refs.append(("optimal while extended" if kind == "retract" else "optimal after", la / res.step_mm))
    return refs


def _legend_title(groups: Sequence[Group], p: MetricParams) -> str:
    n = len(groups[0].run_keys)
    return f"mean of {n} runs, moving average {p.smooth} ep.,\n{p.level:.0%} bootstrap band"


def figure_steps(res: Results, groups: Sequence[Group], p: MetricParams, log_y: bool,
                 varying: Sequence[str], *, label: str | None = None) -> Figure:
    """Figs. 2/3: mean steps per episode over runs, one curve per change start.

    Args:
        label: who is shown, in the title (default: the groups' method).
    """
    ax = new_axes(None, (7.5, 4.5))
    who = label or groups[0].method
    plot_curves(_curves(groups, "steps", p, p.smooth), ax, ylabel="steps per episode", log_y=log_y,
                refs=_refs(res, groups), legend_title=_legend_title(groups, p),
                title=_title(f"{who}: steps to the goal", groups, varying))
    return _fig(ax)


def figure_detections(groups: Sequence[Group], p: MetricParams, varying: Sequence[str], *,
                      label: str | None = None) -> Figure:
    """Fig. 4: mean detections per episode over runs, one curve per change start."""
    ax = new_axes(None, (7.5, 4.5))
    who = label or groups[0].method
    plot_curves(_curves(groups, "detections", p, p.smooth), ax, ylabel="detections per episode",
                legend_title=_legend_title(groups, p),
                title=_title(f"{who}: detections of a change", groups, varying))
    return _fig(ax)


def detector_label(g: Group) -> str:
    """``QL`` for the method without a detector, else the detector's name."""
    return "QL (no detector)" if g.detector == "none" else g.detector


def figure_compare(res: Results, groups: Sequence[Group], p: MetricParams, log_y: bool,
                   varying: Sequence[str]) -> Figure:
    """Mean steps per episode of every detector on one change (kind and start)."""
    ax = new_axes(None, (7.5, 4.5))
    g0 = groups[0]
    plot_curves(_curves(groups, "steps", p, p.smooth, label=detector_label, one_window=True), ax,
                ylabel="steps per episode", log_y=log_y, refs=_refs(res, groups),
                legend_title=_legend_title(groups, p),
                title=_title(f"{g0.change_label()}: steps to the goal by detector", groups, varying))
    return _fig(ax)


def figure_policy(res: Results, g: Group, p: MetricParams) -> Figure | None:
    """Greedy actions (first seed) over per-state detections (mean over runs) at snapshots."""
    snaps = [res.snapshot(k) for k in g.run_keys]
    if snaps[0] is None:
        return None
    eps = snaps[0]["episodes"]
    same = [s for s in snaps if s is not None and np.array_equal(s["episodes"], eps)]
    det = np.mean([s["detections"] for s in same], axis=0)  # (K, S) cumulative
    pick = _snapshot_choice(g, eps)
    fig = Figure(figsize=(5.6 * len(pick), 5.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(pick)))
    prev, prev_det = -1, np.zeros(det.shape[1])
    counts = []
    for k in pick:
        counts.append(det[k] - prev_det)
        prev_det = det[k]
    top = max(float(np.max(counts)), 1e-9)
    aff = res.affected(g.kind, g.layout_path) if g.changes else None
    for ax, k, cnt in zip(axes, pick, counts, strict=True):
        e = int(eps[k])
        plot_policy(res.layout_of(g.layout_path), snaps[0]["q"][k], cnt, ax, progress=_progress(g, e + 1), vmax=top,
                    marked=aff, goal_moved=g.kind == "goal" and e + 1 >= g.start,
                    title=f"after episode {e}: greedy actions (seed {g.seeds[0]})\n"
                          f"detections in episodes {prev + 1}-{e}, mean of {len(same)} runs")
        prev = e
    note = " (dashed cells: affected, ground truth)" if aff is not None else ""
    who = g.method if g.paper else f"{g.method} {g.detector}"
    fig.suptitle(f"{who}, {g.change_label()}{note}", fontsize=11)
    return fig


def figure_entropy(typed: Sequence[Typed], cp: ClassifyParams, p: MetricParams,
                   varying: Sequence[str], *, label: str | None = None) -> Figure:
    """The mean entropy curves the classification used, its derivative, and the phases.

    Top: smoothed mean entropy per change start (with its type and t_EC marked) and the
    phase reference with the phase boundaries. Bottom: the smoothed derivative dH over
    the examined window of each change, with each one's burst threshold.
    """
    fig = Figure(figsize=(8.0, 6.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    ref_text = typed[0].reference_text
    # no-change runs are drawn as the phase reference itself
    shown = [t for t in typed if t.group.changes or ref_text != "no-change runs"]
    groups = [t.group for t in shown]
    curves = [replace(c, label=f"{c.label}: {t.result.label}") if t.group.changes else c
              for c, t in zip(_curves(groups, "entropy", p, cp.smooth, arrays=[t.data for t in shown]),
                              shown, strict=True)]
    ref = typed[0].reference
    curves.append(Curve(f"no change: phase reference ({ref_text})", np.arange(ref.size),
                        M.smooth(ref, cp.phase_smooth)))
    basis = {"all": "all reachable states", "affected": "the affected states",
             "visited": "the states visited in each episode"}[typed[0].basis]
    plot_curves(curves, top, ylabel=f"mean policy entropy\nover {basis}", xlabel="",
                legend_title=f"moving average {cp.smooth} ep. (reference {cp.phase_smooth})",
                title=_title(f"{label or typed[0].group.method}: entropy and classification",
                             [t.group for t in typed], varying))
    plot_phases(typed[0].result.phases, top, end=max(g.episodes for g in groups) if groups else None)
    dcurves, thresholds = [], []
    for i, t in enumerate(shown):
        g = t.group
        if not (g.changes and math.isfinite(t.result.rise.t_ec)):
            continue
        e = int(t.result.rise.t_ec)
        s = M.smooth(t.data.mean(0), cp.smooth)
        top.plot([e], [s[e]], marker="X", markersize=10, color=style(i)["color"],
                 markeredgecolor="black", linestyle="none", zorder=7)
    for t in shown:
        g = t.group
        if not g.changes:
            continue
        d = M.derivative(M.smooth(t.data.mean(0), cp.smooth))
        lo, hi = g.start, min(g.episodes, g.end + cp.post + 1)
        x = np.arange(lo, hi)
        dcurves.append(Curve(g.change_label(), x, d[lo:hi], window=(g.start, g.end)))
        thresholds.append(t.result.rise.slope_threshold)
    plot_curves(dcurves, bottom, ylabel="dH / episode", markers=False)
    for i, thr in enumerate(thresholds):
        bottom.axhline(thr, color=style(i)["color"], linestyle=style(i)["linestyle"], linewidth=0.7)
    if bottom.get_legend() is not None:
        bottom.get_legend().remove()
    bottom.axhline(0.0, color="black", linewidth=0.6)
    bottom.set_title("smoothed derivative in each examined window; horizontal lines: burst thresholds",
                     fontsize=8)
    return fig


def _split(groups: Sequence[Group]) -> dict[tuple[tuple[str, str], ...], list[Group]]:
    out: dict[tuple[tuple[str, str], ...], list[Group]] = {}
    for g in groups:
        out.setdefault(g.condition, []).append(g)
    return out


def _suffix(cond: tuple[tuple[str, str], ...], varying: Sequence[str]) -> str:
    parts = [f"{n.rsplit('.', 1)[-1]}-{v}" for n, v in cond if n in varying]
    return ("__" + "_".join(re.sub(r"[^A-Za-z0-9._+-]+", "", x) for x in parts)) if parts else ""


def paper_only(groups: Sequence[Group]) -> bool:
    """Whether the groups are the paper's case: QL and PD-macd only, one kind of change."""
    return all(g.paper for g in groups) and len({g.kind for g in groups if g.changes}) <= 1


def paper_view(groups: Sequence[Group]) -> list[Group]:
    """The groups the paper's figures show: QL and PD-macd, the first kind of change in
    :data:`KINDS` order (extend if present) and the no-change runs."""
    pg = [g for g in groups if g.paper]
    kinds = [k for k in KINDS if k != "none" and any(g.kind == k for g in pg)]
    return [g for g in pg if not g.changes or g.kind == kinds[0]] if kinds else pg


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]+", "", text)


def _per_detector(res: Results, gs: Sequence[Group], typed: Sequence[Typed], sfx: str, p: MetricParams,
                  cp: ClassifyParams, log_y: bool, varying: Sequence[str]) -> Iterator[tuple[str, Figure]]:
    """Figures of a table with more than the paper's case: per detector and change kind
    (steps, detections, entropy), per change kind and start (the detectors compared),
    and the policy per group."""
    dets = sorted({g.detector for g in gs}, key=detector_order)
    for det in dets:
        mine = [g for g in gs if g.detector == det]
        kinds = [k for k in KINDS if k != "none" and any(g.kind == k for g in mine)] or ["none"]
        who = detector_label(mine[0]) if det == "none" else f"{mine[0].method} {det}"
        for kind in kinds:
            sel = [g for g in mine if g.kind == kind or not g.changes]
            yield f"steps_{_slug(det)}_{kind}{sfx}", figure_steps(res, sel, p, log_y, varying, label=who)
            if det != "none":
                yield (f"detections_{_slug(det)}_{kind}{sfx}",
                       figure_detections(sel, p, varying, label=who))
            ids = {id(g) for g in sel}
            mt = [t for t in typed if id(t.group) in ids]
            if mt:
                yield f"entropy_{_slug(det)}_{kind}{sfx}", figure_entropy(mt, cp, p, varying, label=who)
    changes = sorted({(g.kind, g.start) for g in gs if g.changes},
                     key=lambda ks: (kind_order(ks[0]), ks[1]))
    for kind, start in changes:
        sel = sorted((g for g in gs if g.changes and g.kind == kind and g.start == start),
                     key=lambda g: detector_order(g.detector))
        yield f"compare_{kind}_{start}{sfx}", figure_compare(res, sel, p, log_y, varying)
    for g in gs:
        fig = figure_policy(res, g, p)
        if fig is not None:
            where = f"{g.kind}_start{g.start}" if g.changes else "nochange"
            yield f"policy_{_slug(g.detector)}_{where}{sfx}", fig


def build_figures(res: Results, groups: Sequence[Group], typed: Sequence[Typed], p: MetricParams,
                  cp: ClassifyParams, log_y: bool) -> Iterator[tuple[str, Figure]]:
    """Yield (file stem, Figure) for every figure of ``dynrl plot``, one at a time.

    Always the paper's figures (fig1; fig2/fig3/fig4 from QL and PD-macd). When the
    table holds more than the paper's case (other detectors, several kinds of change),
    the entropy and policy figures are drawn per detector and kind, with the
    per-detector steps and detections figures and the comparisons (see docs/metrics.md).
    """
    varying = varying_conditions(groups)
    paper = paper_only(groups)
    yield "fig1_layout", figure_layout(res, groups, p)
    for cond, gs in _split(groups).items():
        sfx = _suffix(cond, varying)
        pv = paper_view(gs)
        for method, stem in (("QL", "fig2_steps_ql"), ("PD", "fig3_steps_pd")):
            mg = [g for g in pv if g.method == method]
            if mg:
                yield stem + sfx, figure_steps(res, mg, p, log_y, varying)
        pd = [g for g in pv if g.method == "PD"]
        if pd:
            yield "fig4_detections_pd" + sfx, figure_detections(pd, p, varying)
        if not paper:
            yield from _per_detector(res, gs, typed, sfx, p, cp, log_y, varying)
            continue
        for method in sorted({g.method for g in gs}):
            mt = [t for t in typed if t.group.condition == cond and t.group.method == method]
            yield f"entropy_{method.lower()}{sfx}", figure_entropy(mt, cp, p, varying)
        for g in gs:
            fig = figure_policy(res, g, p)
            if fig is not None:
                where = f"start{g.start}" if g.changes else "nochange"
                yield f"policy_{g.method.lower()}_{where}{sfx}", fig

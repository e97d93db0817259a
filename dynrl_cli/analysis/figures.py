"""The figures of ``dynrl plot`` (``figure_*`` -> ``Figure``), built from the plot
functions of :mod:`dynrl_cli.analysis.plots` (re-exported here) and from data computed
beforehand (rollouts, paired differences). Nothing here saves a file or simulates; the
CLI saves.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis.adaptation import progress_at, reference_of
from dynrl_cli.analysis.classify import ClassifyParams
from dynrl_cli.analysis.paired import PairedCurve, paired_curves
from dynrl_cli.analysis.plots import (
    CHANGING_WALL,
    REF_LINE,
    STYLES,
    WALL,
    Curve,
    count_colorbar,
    new_axes,
    plot_curves,
    plot_layout,
    plot_phases,
    plot_policy,
    style,
)
from dynrl_cli.analysis.report import (
    KINDS,
    Group,
    MetricParams,
    Results,
    Typed,
    condition_text,
    detector_order,
    kind_order,
    varying_conditions,
)
from dynrl_cli.analysis.rollout import LayoutFigure, fig1_data
from dynrl_cli.world.layout import Layout

__all__ = ["CHANGING_WALL", "REF_LINE", "STYLES", "WALL", "Curve", "new_axes", "plot_curves", "plot_layout",
           "plot_phases", "plot_policy", "progress_at", "style"]


#: Resolution of the saved figures (dots per inch).
DPI = 150
#: zlib level of the PNGs: 3 instead of Pillow's 6 costs a quarter less time for the same
#: size within 2 % (measured on the paper's figures: 0.69 s against 0.94 s, 3.7 MB
#: against 3.8 MB for the 13).
PNG_COMPRESS = 3


def save_figure(fig: Figure, path: Path, dpi: int = DPI) -> None:
    """Save ``fig`` (format from the suffix) and free its artists at once."""
    import gc

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    if path.suffix.lower() == ".png":
        fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS})
    else:
        fig.savefig(path, dpi=dpi)
    # a figure's reference cycles wait for the collector: run it now, cheap once the
    # libraries' objects are frozen (gc.freeze, in the CLI). Not fig.clear(): it clears
    # every axes first, which costs as much as creating them.
    gc.collect()


# --- the figures of dynrl plot ---------------------------------------------------------

def framed(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, *, left: float = 0.85,
           right: float = 0.2, bottom: float = 0.55, top: float = 0.45, wgap: float = 0.3, hgap: float = 0.3,
           sharex: bool = False, **grid: Any) -> tuple[Figure, np.ndarray]:
    """A figure of ``nrows`` x ``ncols`` axes on a fixed frame: margins and gaps in inches
    (room for tick labels and axis labels left and below, the title above), so it needs no
    layout engine (a quarter to a third of a curve figure's drawing time otherwise). The
    curve figures know their decorations (one-line titles, labels of a few characters), so
    a frame fits them; ``grid`` goes to the grid spec (``height_ratios``, ``sharex``...)."""
    w, h = figsize
    fig = Figure(figsize=figsize)
    aw = (w - left - right - (ncols - 1) * wgap) / ncols
    ah = (h - bottom - top - (nrows - 1) * hgap) / nrows
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex, gridspec_kw={
        "left": left / w, "right": 1 - right / w, "bottom": bottom / h, "top": 1 - top / h,
        "wspace": wgap / aw, "hspace": hgap / ah, **grid})
    return fig, axes


def _snapshot_choice(g: Group, episodes: np.ndarray) -> list[int]:
    """Indices of up to three snapshots: last before the change, first after it, last."""
    eps = [int(e) for e in episodes]
    pick = [i for i, e in enumerate(eps) if e < g.start][-1:] if g.changes else []
    pick += [i for i, e in enumerate(eps) if e >= g.end][:1] if g.changes else []
    pick.append(len(eps) - 1)
    return sorted(set(pick))


def figure_layout(layout: Layout, data: LayoutFigure, step_mm: float) -> Figure:
    """Fig. 1: the room before and after the change, with the greedy and the behaviour
    (Boltzmann, heading noise) rollouts of one seed computed beforehand
    (:func:`dynrl_cli.analysis.rollout.fig1_data`), and the start state's Q margin."""
    # a fixed frame: three-line panel titles and the suptitle above, the tick labels, the
    # axis label and a legend of up to three rows below each square panel
    fig, grid = framed((11.0, 6.9), 1, 2, left=0.75, right=0.3, top=1.1, bottom=1.3, wgap=0.95)
    axes = grid[0]
    for ax, panel in zip(axes, data.panels, strict=True):
        trajs = []
        for r in panel.rollouts:
            what = "greedy" if r.policy == "greedy" else "behaviour (Boltzmann)"
            trajs.append((f"{what}: {r.outcome()}", r.xy))
        which = "after the change (final wall)" if panel.after else "before the change (initial wall)"
        margin = (f"\nQ after ep. {panel.episode}; start state's best two Q-values differ by {panel.margin:.4f}"
                  if math.isfinite(panel.margin) else "")
        plot_layout(layout, ax, progress=panel.progress, ghost_progress=0.0 if panel.after else None,
                    trajectories=trajs,
                    title=f"{which}\nshortest path {panel.length_mm:.0f} mm = {panel.length_mm / step_mm:.1f} steps"
                          + margin)
    fig.suptitle(f"room {layout.name!r}: {layout.grid.nx} x {layout.grid.ny} states; "
                 f"{data.source}, seed {data.seed}", fontsize=11)
    return fig


def closure_of(res: Results | None, g: Group) -> float | None:
    """The closure episode of ``g``'s change (the first whose shortest path differs from
    the pre-change one) when it falls within the runs; None without a change or ``res``."""
    if res is None or not g.changes or g.closed_room:
        return None
    c = reference_of(res, g).closure
    return float(c) if c < g.episodes else None


def _curves(groups: Sequence[Group], attr: str, p: MetricParams, window: int,
            label: Callable[[Group], str] = Group.change_label, one_window: bool = False,
            arrays: Sequence[np.ndarray] | None = None, res: Results | None = None) -> list[Curve]:
    """Mean curves with bands; ``one_window``: shade the change window of the first only
    (for curves that share one change); ``arrays``: the (R, T) data of each group instead
    of its attribute ``attr``; ``res``: mark each change's closure episode."""
    out = []
    for i, g in enumerate(groups):
        data = getattr(g, attr) if arrays is None else arrays[i]
        mean, lo, hi = M.curve_band(data, window, p.band_boot, p.level, p.seed)
        x = np.arange(g.episodes)
        shade = g.changes and g.start < g.episodes and not (one_window and i > 0)
        out.append(Curve(label(g), x, mean, lo, hi, (g.start, g.end) if shade else None,
                         closure_of(res, g) if shade else None))
    return out


def detection_bins(g: Group, width: int) -> np.ndarray:
    """(R, bins) each run's detections summed over consecutive bins of ``width`` episodes
    (the last bin may be shorter)."""
    d = np.asarray(g.detections, dtype=np.float64)[:, :g.episodes]
    return np.asarray(np.add.reduceat(d, np.arange(0, g.episodes, width), axis=1))


def binned_curves(groups: Sequence[Group], p: MetricParams, width: int, res: Results | None = None
                  ) -> list[Curve]:
    """Detections per run in consecutive bins of ``width`` episodes (mean over runs, with
    a bootstrap band over runs), drawn as steps: a rare detection is a low bar over its
    bin, not a spike."""
    out = []
    for g in groups:
        t = g.episodes
        edges = np.arange(0, t, width)
        mean, lo, hi = M.curve_band(detection_bins(g, width), 1, p.band_boot, p.level, p.seed)
        x = np.r_[edges, t].astype(np.float64)
        shade = g.changes and g.start < t
        out.append(Curve(g.change_label(), x, np.r_[mean, mean[-1]], np.r_[lo, lo[-1]], np.r_[hi, hi[-1]],
                         (g.start, g.end) if shade else None, closure_of(res, g) if shade else None,
                         drawstyle="steps-post"))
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


def _closed_ref(closed: Group | None, p: MetricParams) -> list[tuple[str, float]]:
    """The closed room's level as a reference line: the final level (last ``tail``
    episodes of the smoothed mean) of the post-change-room control."""
    if closed is None:
        return []
    lev = float(M.final_level(M.smooth(closed.steps.mean(0), p.smooth), p.tail))
    who = "QL" if closed.detector == "none" else closed.method
    return [(f"changed room from episode 0 ({who}): final level {lev:.0f}", lev)]


def figure_steps(res: Results, groups: Sequence[Group], p: MetricParams, log_y: bool,
                 varying: Sequence[str], *, label: str | None = None, closed: Group | None = None) -> Figure:
    """Figs. 2/3: mean steps per episode over runs, one curve per change start, each
    change's closure marked.

    Args:
        label: who is shown, in the title (default: the groups' method).
        closed: the post-change-room control whose final level is drawn (the asymptote).
    """
    ax = framed((7.5, 4.5))[1][0, 0]
    who = label or groups[0].method
    plot_curves(_curves(groups, "steps", p, p.smooth, res=res), ax, ylabel="steps per episode", log_y=log_y,
                refs=_refs(res, groups) + _closed_ref(closed, p), legend_title=_legend_title(groups, p),
                title=_title(f"{who}: steps to the goal", groups, varying))
    return _fig(ax)


#: Width (episodes) of the bins of fig. 4's detection rate.
DETECTION_BIN = 25


def figure_detections(groups: Sequence[Group], p: MetricParams, varying: Sequence[str], *,
                      label: str | None = None, res: Results | None = None) -> Figure:
    """Fig. 4: detections per run in bins of :data:`DETECTION_BIN` episodes (mean over
    runs, bootstrap band, linear axis), one curve per change start and the no-change
    control where the table has it, each closure marked (with ``res``); bottom the
    cumulative detections per run."""
    fig, axes = framed((7.5, 7.0), 2, 1, left=0.95, hgap=0.35, sharex=True, height_ratios=(3, 2))
    top, bottom = axes[:, 0]
    who = label or groups[0].method
    n = len(groups[0].run_keys)
    plot_curves(binned_curves(groups, p, DETECTION_BIN, res), top,
                ylabel=f"detections per run\nper {DETECTION_BIN} episodes", xlabel="", markers=False,
                legend_title=f"mean of {n} runs per bin of {DETECTION_BIN} ep.,\n{p.level:.0%} bootstrap band",
                title=_title(f"{who}: detections of a change", groups, varying))
    top.set_ylim(bottom=0)
    cum = []
    for g in groups:
        c = np.cumsum(g.detections, axis=1)
        lo, hi = M.curve_band(c, 1, p.band_boot, p.level, p.seed)[1:]
        shade = g.changes and g.start < g.episodes
        cum.append(Curve(g.change_label(), np.arange(g.episodes), c.mean(0), lo, hi,
                         (g.start, g.end) if shade else None, closure_of(res, g) if shade else None))
    plot_curves(cum, bottom, ylabel="cumulative detections per run")
    if bottom.get_legend() is not None:
        bottom.get_legend().remove()
    if not any(not g.changes for g in groups):
        bottom.set_title("no no-change control in this table", fontsize=8)
    return fig


def figure_paired(data: Sequence[PairedCurve], who: str, p: MetricParams, varying: Sequence[str],
                  groups: Sequence[Group]) -> Figure:
    """PD - QL paired by seed: left, the smoothed mean per-episode difference of steps
    with its bootstrap band, one curve per change start; right, per change start, the
    difference of the area over the optimum per seed (dots) and its mean with the t interval."""
    fig, axes = framed((11.0, 4.6), 1, 2, wgap=1.25, top=0.5, width_ratios=(2, 1))
    left, right = axes[0]
    curves = [Curve(f"{d.label} ({d.area_test.pairs} seeds)", d.x, d.mean, d.lo, d.hi, (d.start, d.end),
                    d.closure) for d in data]
    plot_curves(curves, left, ylabel=f"{who} steps per episode",
                legend_title=f"mean paired difference, moving average {p.smooth} ep.,\n"
                             f"{p.level:.0%} bootstrap band over seeds",
                title=_title(f"{who}, paired by seed", groups, varying))
    left.axhline(0.0, color="black", linewidth=0.8)
    for i, d in enumerate(data):
        st = style(i)
        x = np.full(d.area.size, float(i)) + np.linspace(-0.15, 0.15, d.area.size)
        right.plot(x, d.area, linestyle="none", marker=st["marker"], color=st["color"], alpha=0.5,
                   markerfacecolor="white", label=f"start {d.start}: seeds")
        t = d.area_test
        if math.isfinite(t.lo):
            right.errorbar([i], [t.diff], yerr=[[t.diff - t.lo], [t.hi - t.diff]], color="black",
                           marker="o", capsize=5, linewidth=1.5, zorder=5)
        else:
            right.plot([i], [t.diff], marker="o", color="black", zorder=5)
    right.axhline(0.0, color="black", linewidth=0.8)
    right.set_xticks(range(len(data)), [f"start {d.start}" for d in data])
    right.set_ylabel(f"{who} area over the optimum\n(steps x episodes)")
    right.set_title(f"per seed, mean and {p.level:.0%} t interval", fontsize=9)
    right.grid(True, color="0.9", linewidth=0.6)
    return fig


def detector_label(g: Group) -> str:
    """``QL`` for the method without a detector, else the detector's name."""
    return "QL (no detector)" if g.detector == "none" else g.detector


def figure_compare(res: Results, groups: Sequence[Group], p: MetricParams, log_y: bool,
                   varying: Sequence[str]) -> Figure:
    """One change (kind and start): top, the mean steps per episode of every detector;
    bottom, each detector minus QL paired by seed (smoothed mean of the per-episode
    differences with its bootstrap band over seeds), where the overlaid curves of the top
    hide what differs."""
    g0 = groups[0]
    base = next((g for g in groups if g.detector == "none"), None)
    others = [g for g in groups if g is not base]
    found = [(g, paired_curves(res, [base], [g], p)) for g in others] if base is not None else []
    pairs = [(g, pc[0]) for g, pc in found if pc]
    fig, axes = framed((7.5, 7.6 if pairs else 4.5), 2 if pairs else 1, 1, hgap=0.35, sharex=True,
                       height_ratios=(3, 2) if pairs else None)
    ax = axes[0, 0]
    plot_curves(_curves(groups, "steps", p, p.smooth, label=detector_label, one_window=True, res=res), ax,
                ylabel="steps per episode", log_y=log_y, refs=_refs(res, groups),
                legend_title=_legend_title(groups, p), xlabel="" if pairs else "episode",
                title=_title(f"{g0.change_label()}: steps to the goal by detector", groups, varying))
    if pairs:
        low = axes[1, 0]
        # the same styles as the curves above (the first style is QL's)
        curves = [Curve(f"{detector_label(g)} - QL", d.x, d.mean, d.lo, d.hi,
                        (d.start, d.end) if i == 0 else None, closure_of(res, g) if i == 0 else None)
                  for i, (g, d) in enumerate(pairs)]
        plot_curves([Curve("", np.array([]), np.array([])), *curves], low, markers=False,
                    ylabel="minus QL, paired by seed\n(steps per episode)")
        low.axhline(0.0, color="black", linewidth=0.8)
        if low.get_legend() is not None:
            low.get_legend().remove()
        low.set_title(f"paired differences, moving average {p.smooth} ep., {p.level:.0%} band over seeds",
                      fontsize=8)
    return fig


#: The policy figure's frame (inches): margins for the tick labels and axis labels left
#: and below, the suptitle and two-line panel titles above, the colorbar and its label
#: right, and the gap between panels.
POLICY_FRAME = {"left": 0.72, "bottom": 0.55, "top": 0.88, "right": 1.0, "gap": 0.22, "panel": 4.1,
                "bar": 0.16, "bar_gap": 0.14}


def _policy_grid(n: int) -> tuple[Figure, np.ndarray, Axes]:
    """The policy figure's ``n`` square panels and colorbar axes at fixed positions
    (:data:`POLICY_FRAME`): the panels are alike (the same room, two-line titles), so
    their places are known and the figure needs no layout engine, a third of its drawing
    time otherwise."""
    f = POLICY_FRAME
    w = f["left"] + n * f["panel"] + (n - 1) * f["gap"] + f["right"]
    h = f["bottom"] + f["panel"] + f["top"]
    fig = Figure(figsize=(w, h))
    axes = np.array([fig.add_axes((
        (f["left"] + i * (f["panel"] + f["gap"])) / w, f["bottom"] / h, f["panel"] / w, f["panel"] / h))
        for i in range(n)])
    x = f["left"] + n * f["panel"] + (n - 1) * f["gap"] + f["bar_gap"]
    cax = fig.add_axes((x / w, (f["bottom"] + 0.1 * f["panel"]) / h, f["bar"] / w, 0.8 * f["panel"] / h))
    return fig, axes, cax


def figure_policy(res: Results, g: Group, p: MetricParams) -> Figure | None:
    """Greedy actions (first seed) over per-state detections (mean over runs) at snapshots."""
    snaps = [res.snapshot(k) for k in g.run_keys]
    if snaps[0] is None:
        return None
    eps = snaps[0]["episodes"]
    same = [s for s in snaps if s is not None and np.array_equal(s["episodes"], eps)]
    det = np.mean([s["detections"] for s in same], axis=0)  # (K, S) cumulative
    pick = _snapshot_choice(g, eps)
    fig, axes, cax = _policy_grid(len(pick))
    prev, prev_det = -1, np.zeros(det.shape[1])
    counts = []
    for k in pick:
        # per 100 episodes: the panels' windows differ in length (1500, 176, 3324 episodes
        # in the paper's late change), so raw counts would not share one scale
        counts.append((det[k] - prev_det) * 100.0 / max(1, int(eps[k]) - prev))
        prev_det, prev = det[k], int(eps[k])
    prev = -1
    top = float(np.max(counts))
    none = top <= 0.0  # e.g. QL: no detector, an empty scale 0..1 rather than 0..1e-9
    top = 1.0 if none else top
    aff = res.affected(g.kind, g.layout_path) if g.changes else None
    for n, (ax, k, cnt) in enumerate(zip(axes, pick, counts, strict=True)):
        e = int(eps[k])
        plot_policy(res.layout_of(g.layout_path), snaps[0]["q"][k], cnt, ax, progress=progress_at(g, e + 1), vmax=top,
                    marked=aff, goal_moved=g.kind == "goal" and e + 1 >= g.start, colorbar=False,
                    y_ticks=n == 0,
                    title=f"after episode {e}: greedy actions (seed {g.seeds[0]})\n"
                          f"detections / 100 ep. in {prev + 1}-{e}, mean of {len(same)} runs")
        prev = e
    # the panels share one count scale (vmax=top), so one colorbar serves them all
    count_colorbar(axes[0].images[0], list(axes), top, cax=cax,
                   label="detections per state per 100 episodes (none)" if none
                else "detections per state per 100 episodes")
    note = " (dashed cells: affected, ground truth)" if aff is not None else ""
    who = g.method if g.paper else f"{g.method} {g.detector}"
    fig.suptitle(f"{who}, {g.change_label()}{note}", fontsize=11)
    return fig


def figure_entropy(typed: Sequence[Typed], cp: ClassifyParams, p: MetricParams,
                   varying: Sequence[str], *, label: str | None = None, closed: Typed | None = None,
                   res: Results | None = None) -> Figure:
    """The mean entropy curves the classification used, its derivative, and the phases.

    Top: smoothed mean entropy per change start (with its type and t_EC marked) and the
    phase reference with the phase boundaries, and with ``closed`` (the post-change-room
    control on the same basis) the level it settles at. Bottom: the smoothed derivative
    dH over the examined window of each change, with each one's burst threshold.
    """
    fig, axes = framed((8.0, 6.5), 2, 1, left=1.0, hgap=0.35, sharex=True, height_ratios=(2, 1))
    top, bottom = axes[:, 0]
    ref_text = typed[0].reference_text
    # no-change runs are drawn as the phase reference itself
    shown = [t for t in typed if t.group.changes or ref_text != "no-change runs"]
    groups = [t.group for t in shown]
    curves = [replace(c, label=f"{c.label}: {t.result.label}") if t.group.changes else c
              for c, t in zip(_curves(groups, "entropy", p, cp.smooth, arrays=[t.data for t in shown], res=res),
                              shown, strict=True)]
    ref = typed[0].reference
    curves.append(Curve(f"no change: phase reference ({ref_text})", np.arange(ref.size),
                        M.smooth(ref, cp.phase_smooth)))
    basis = {"all": "all reachable states", "affected": "the affected states",
             "visited": "the states visited in each episode"}[typed[0].basis]
    refs: list[tuple[str, float]] = []
    if closed is not None and closed.basis == typed[0].basis:
        lev = float(M.final_level(M.smooth(closed.data.mean(0), cp.smooth), p.tail))
        refs.append((f"changed room from episode 0: final level {lev:.2f}", lev))
    plot_curves(curves, top, ylabel=f"mean policy entropy\nover {basis}", xlabel="", refs=refs,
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
    return (all(g.paper for g in groups)
            and len({g.kind for g in groups if g.changes and not g.closed_room}) <= 1)


def paper_view(groups: Sequence[Group]) -> list[Group]:
    """The groups the paper's figures show: QL and PD-macd, the first kind of change in
    :data:`KINDS` order (extend if present) and the no-change runs."""
    pg = [g for g in groups if g.paper and not g.closed_room]
    kinds = [k for k in KINDS if k != "none" and any(g.kind == k for g in pg)]
    return [g for g in pg if not g.changes or g.kind == kinds[0]] if kinds else pg


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]+", "", text)


#: A figure to draw: its file stem and the call that builds it (None: nothing to draw).
Job = tuple[str, Callable[[], Figure | None]]


def _paired_figure(res: Results, ql: Sequence[Group], pd: Sequence[Group], p: MetricParams,
                   varying: Sequence[str], pv: Sequence[Group]) -> Figure | None:
    pairs = paired_curves(res, ql, pd, p)
    return figure_paired(pairs, "PD - QL", p, varying, pv) if pairs else None


def _per_detector(res: Results, gs: Sequence[Group], typed: Sequence[Typed], sfx: str, p: MetricParams,
                  cp: ClassifyParams, log_y: bool, varying: Sequence[str]) -> Iterator[Job]:
    """Figures of a table with more than the paper's case: per detector and change kind
    (steps, detections, entropy), per change kind and start (the detectors compared),
    and the policy per group."""
    closed = [g for g in gs if g.closed_room]
    gs = [g for g in gs if not g.closed_room]
    dets = sorted({g.detector for g in gs}, key=detector_order)
    for det in dets:
        mine = [g for g in gs if g.detector == det]
        own = next((c for c in closed if c.detector == det), next((c for c in closed if c.detector == "none"), None))
        kinds = [k for k in KINDS if k != "none" and any(g.kind == k for g in mine)] or ["none"]
        who = detector_label(mine[0]) if det == "none" else f"{mine[0].method} {det}"
        for kind in kinds:
            sel = [g for g in mine if g.kind == kind or not g.changes]
            cl = own if own is not None and own.kind == ("goal" if kind == "goal" else "abrupt") else None
            yield (f"steps_{_slug(det)}_{kind}{sfx}",
                   partial(figure_steps, res, sel, p, log_y, varying, label=who, closed=cl))
            if det != "none":
                yield (f"detections_{_slug(det)}_{kind}{sfx}",
                       partial(figure_detections, sel, p, varying, label=who, res=res))
            ids = {id(g) for g in sel}
            mt = [t for t in typed if id(t.group) in ids]
            if mt:
                yield (f"entropy_{_slug(det)}_{kind}{sfx}",
                       partial(figure_entropy, mt, cp, p, varying, label=who, res=res))
    changes = sorted({(g.kind, g.start) for g in gs if g.changes},  # (closed-room controls left out above)
                     key=lambda ks: (kind_order(ks[0]), ks[1]))
    for kind, start in changes:
        sel = sorted((g for g in gs if g.changes and g.kind == kind and g.start == start),
                     key=lambda g: detector_order(g.detector))
        yield f"compare_{kind}_{start}{sfx}", partial(figure_compare, res, sel, p, log_y, varying)
    for g in gs:
        where = f"{g.kind}_start{g.start}" if g.changes else "nochange"
        yield f"policy_{_slug(g.detector)}_{where}{sfx}", partial(figure_policy, res, g, p)


def needs_classification(name: str) -> bool:
    """Whether the job ``name`` of :func:`figure_jobs` draws the classification (its
    builder holds the classified groups)."""
    return name.startswith("entropy_")


def figure_jobs(res: Results, groups: Sequence[Group], typed: Sequence[Typed], p: MetricParams,
                cp: ClassifyParams, log_y: bool, *, varying: Sequence[str] | None = None,
                paper: bool | None = None, fig1: bool = True) -> list[Job]:
    """Every figure of ``dynrl plot`` as (file stem, builder), in drawing order; nothing is
    computed until a builder is called. A builder returns None
    when its figure has nothing to show (no snapshots, no seed in common). Arguments as
    :func:`build_figures`."""
    if varying is None:
        varying = varying_conditions(groups)
    if paper is None:
        paper = paper_only(groups)
    jobs: list[Job] = []
    if fig1:
        def layout_figure() -> Figure:
            f1 = fig1_data(res, groups, p.greedy_steps, p.seed)
            return figure_layout(res.layout_of(f1.layout_path), f1, res.step_mm)

        jobs.append(("fig1_layout", layout_figure))
    for cond, gs in _split(groups).items():
        sfx = _suffix(cond, varying)
        pv = paper_view(gs)
        closed = [g for g in gs if g.closed_room and g.paper]
        for method, stem in (("QL", "fig2_steps_ql"), ("PD", "fig3_steps_pd")):
            mg = [g for g in pv if g.method == method]
            kind = next((g.kind for g in mg if g.changes), "extend")
            ck = "goal" if kind == "goal" else "abrupt"
            cl = next((c for c in closed if c.method == method and c.kind == ck),
                      next((c for c in closed if c.detector == "none" and c.kind == ck), None))
            if mg:
                jobs.append((stem + sfx, partial(figure_steps, res, mg, p, log_y, varying, closed=cl)))
        pd = [g for g in pv if g.method == "PD"]
        if pd:
            jobs.append(("fig4_detections_pd" + sfx, partial(figure_detections, pd, p, varying, res=res)))
        ql = [g for g in pv if g.method == "QL"]
        if ql and pd:
            jobs.append(("fig5_paired_pd_ql" + sfx, partial(_paired_figure, res, ql, pd, p, varying, pv)))
        if not paper:
            jobs.extend(_per_detector(res, gs, typed, sfx, p, cp, log_y, varying))
            continue
        for method in sorted({g.method for g in gs}):
            mt = [t for t in typed if t.group.condition == cond and t.group.method == method
                  and not t.group.closed_room]
            tc = next((t for t in typed if t.group.condition == cond and t.group.method == method
                       and t.group.closed_room), None)
            if mt:
                jobs.append((f"entropy_{method.lower()}{sfx}", partial(figure_entropy, mt, cp, p, varying, closed=tc,
                                                                            res=res)))
        for g in gs:
            if g.closed_room:
                continue
            where = f"start{g.start}" if g.changes else "nochange"
            jobs.append((f"policy_{g.method.lower()}_{where}{sfx}", partial(figure_policy, res, g, p)))
    return jobs


def build_figures(res: Results, groups: Sequence[Group], typed: Sequence[Typed], p: MetricParams,
                  cp: ClassifyParams, log_y: bool, *, varying: Sequence[str] | None = None,
                  paper: bool | None = None, fig1: bool = True) -> Iterator[tuple[str, Figure]]:
    """Yield (file stem, Figure) for every figure of ``dynrl plot``, one at a time.

    Always the paper's figures (fig1 unless ``fig1`` is False; fig2-fig5 from QL and
    PD-macd). ``varying`` and ``paper`` describe the whole table when ``groups`` is a part
    of it (:func:`dynrl_cli.analysis.pipeline.plot_all` draws part by part). When the
    table holds more than the paper's case (other detectors, several kinds of change),
    the entropy and policy figures are drawn per detector and kind, with the
    per-detector steps and detections figures and the comparisons (see docs/metrics.md).
    """
    for name, build in figure_jobs(res, groups, typed, p, cp, log_y, varying=varying, paper=paper, fig1=fig1):
        fig = build()
        if fig is not None:
            yield name, fig

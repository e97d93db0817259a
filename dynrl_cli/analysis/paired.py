"""Paired comparisons of every method with QL on the same change (``paired.csv``).

For each change block (kind, start, duration, swept values) the group without a detector
(QL) is the baseline; every other group of the block is compared with it on the seeds
both have: per-run metrics by a paired t interval and test, curve metrics by a paired
bootstrap. The table counts its comparisons and gives Holm-adjusted p-values
(docs/metrics.md, "Paired comparisons").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from dynrl_cli.analysis import adaptation as A
from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis import stats as S
from dynrl_cli.analysis.common import MetricParams, detector_order
from dynrl_cli.analysis.groups import Group
from dynrl_cli.analysis.loading import Results

#: (metric, how): per-run metrics use a paired t interval, curve metrics a paired bootstrap.
PAIRED_METRICS = (("area", "t"), ("area_vs_control", "t"), ("area_window", "t"),
                  ("area_window_vs_closed", "t"), ("final_level", "t"),
                  ("peak", "bootstrap"), ("recovery", "bootstrap"))
ALPHA = 0.05


def _per_run(res: Results, g: Group, groups: Sequence[Group], p: MetricParams, name: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, values) of one per-run metric of ``g``."""
    if name == "area":
        return g.seeds, A.run_area(g, A.reference_of(res, g))
    if name == "final_level":
        return g.seeds, A.run_final(g, p)
    if name == "area_window":
        v = A.run_area_window(g, A.reference_of(res, g), p.area_window)
        return (g.seeds, v) if np.isfinite(v).all() else (np.array([], dtype=int), np.array([]))
    if name == "area_window_vs_closed":
        return A.run_area_window_vs_closed(g, A.closed_control_of(g, groups), A.reference_of(res, g),
                                           p.area_window)
    return A.run_area_vs_control(g, A.control_of(g, groups))


def _peak(c: np.ndarray, *, s: int) -> np.ndarray:
    return M.peak_after(c, s)


def _recovery(c: np.ndarray, *, e: int, lev: float, tol: float) -> np.ndarray:
    return M.recovery_episodes(c, e, lev, tol)


def compare(res: Results, base: Group, other: Group, groups: Sequence[Group], p: MetricParams,
            level: A.RecoveryLevel | None) -> dict[str, S.Paired]:
    """``other - base`` for every metric of :data:`PAIRED_METRICS`, paired by seed."""
    out: dict[str, S.Paired] = {}
    for name, how in PAIRED_METRICS:
        if how == "t":
            sa, va = _per_run(res, base, groups, p, name)
            sb, vb = _per_run(res, other, groups, p, name)
            if not len(sa) or not len(sb):
                continue
            ia, ib = S.common_seeds(sa, sb)
            out[name] = S.paired_t(vb[ib] - va[ia], p.level)
            continue
        ia, ib = S.common_seeds(base.seeds, other.seeds)
        t = min(base.episodes, other.episodes)
        # smoothed once per run (smoothing is linear, see tables.summary_row)
        a, b = M.smooth(base.steps[ia, :t], p.smooth), M.smooth(other.steps[ib, :t], p.smooth)
        if name == "peak":
            stat = partial(_peak, s=base.start)
        elif level is None:
            continue
        else:
            stat = partial(_recovery, e=base.end, lev=level.level, tol=p.tol)
        out[name] = S.paired_bootstrap(a, b, stat, p.n_boot, p.level, p.seed)
    return out


def paired_rows(res: Results, groups: Sequence[Group], p: MetricParams, varying: Sequence[str],
                *, adjusted: bool = True) -> list[dict[str, Any]]:
    """One row per (change, method other than QL, metric): the mean paired difference
    ``method - QL`` with its interval, p, the number of comparisons in the table and the
    Holm-adjusted p over all of them."""
    levels = A.recovery_levels(res, groups, p)
    blocks: dict[tuple[object, ...], list[Group]] = {}
    for g in groups:
        if g.changes and not g.closed_room and g.start < g.episodes:
            blocks.setdefault(A.block_key(g), []).append(g)
    rows: list[dict[str, Any]] = []
    for k, gs in blocks.items():
        base = next((g for g in gs if g.detector == "none"), None)
        if base is None:
            continue
        for other in sorted((g for g in gs if g is not base), key=lambda g: detector_order(g.detector)):
            for name, x in compare(res, base, other, groups, p, levels.get(k)).items():
                row: dict[str, Any] = {"change_kind": base.kind, "change_start": base.start,
                                       "change_duration": base.duration}
                row.update({n: v for n, v in base.condition if n in varying and n != "change_duration"})
                row.update({"method": other.method, "detector": other.detector, "baseline": base.method,
                            "metric": name, "pairs": x.pairs, "diff": x.diff, "diff_lo": x.lo,
                            "diff_hi": x.hi, "interval": x.method, "p": x.p})
                rows.append(row)
    return adjust(rows) if adjusted else rows


def adjust(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Count the comparisons of ``rows`` and add Holm-adjusted p-values and verdicts over
    all of them (in place; returns ``rows``)."""
    adj = S.holm([r["p"] for r in rows])
    m = int(np.isfinite([r["p"] for r in rows]).sum()) if rows else 0
    for r, a in zip(rows, adj, strict=True):
        r["comparisons"] = m
        r["p_holm"] = float(a)
        x = S.Paired(r["diff"], r["diff_lo"], r["diff_hi"], r["p"], r["pairs"], r["interval"])
        v = S.verdict(x, ALPHA, float(a))
        r["verdict"] = ("higher" if v > 0 else "lower" if v < 0 else "no clear difference")
    return rows


def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if math.isinf(v):
        return "never" if v > 0 else "-never"
    a = abs(v)
    return f"{v:.0f}" if a >= 1000 else f"{v:.1f}" if a >= 10 else f"{v:.2f}"


def format_paired(rows: Sequence[dict[str, Any]], metrics: Sequence[str] = ("area", "area_vs_control",
                                                                            "recovery", "final_level")) -> str:
    """Paired rows as text lines: ``<method> - QL, <kind> start <t_ES>: metric diff [lo, hi] (p, Holm p)``."""
    sel = [r for r in rows if r["metric"] in metrics]
    if not sel:
        return "(no paired comparisons: needs QL and another method on the same change)"
    m = sel[0]["comparisons"]
    lines = [f"{m} comparisons in paired.csv; p: two-sided, paired by seed; Holm: adjusted over all {m}"]
    for r in sel:
        who = r["method"] if r["detector"] in ("macd", "none") else f"{r['method']} {r['detector']}"
        lines.append(f"  {who} - {r['baseline']}, {r['change_kind']} start {r['change_start']}, "
                     f"{r['metric']}: {_num(r['diff'])} [{_num(r['diff_lo'])}, {_num(r['diff_hi'])}] "
                     f"({r['pairs']} seeds, {r['interval']}; p {r['p']:.3g}, Holm {r['p_holm']:.3g}: "
                     f"{r['verdict']})")
    return "\n".join(lines)


@dataclass(frozen=True)
class PairedCurve:
    """The data of the paired figure for one change: ``other - base`` by seed."""

    label: str
    start: int
    end: int
    x: np.ndarray
    mean: np.ndarray
    """(T,) smoothed mean over seeds of the per-episode difference of steps."""
    lo: np.ndarray
    hi: np.ndarray
    area: np.ndarray
    """(pairs,) per seed: the difference of the areas over the optimum."""
    area_test: S.Paired
    closure: float | None = None
    """The change's closure episode, when within the runs."""


def paired_curves(res: Results, base: Sequence[Group], other: Sequence[Group], p: MetricParams
                  ) -> list[PairedCurve]:
    """For every change start both ``base`` and ``other`` have, the per-episode paired
    difference of steps (smoothed mean and bootstrap band over seeds) and the per-seed
    differences of the area with their t interval."""
    out = []
    by_start = {(g.kind, g.start): g for g in base if g.changes and not g.closed_room and g.start < g.episodes}
    for h in sorted((g for g in other if g.changes and (g.kind, g.start) in by_start), key=lambda g: g.start):
        g = by_start[(h.kind, h.start)]
        ia, ib = S.common_seeds(g.seeds, h.seeds)
        if not ia.size:
            continue
        t = min(g.episodes, h.episodes)
        d = h.steps[ib, :t] - g.steps[ia, :t]
        mean, lo, hi = M.curve_band(d, p.smooth, p.band_boot, p.level, p.seed)
        ref = A.reference_of(res, h)
        area = A.run_area(h, ref)[ib] - A.run_area(g, A.reference_of(res, g))[ia]
        out.append(PairedCurve(h.change_label(), h.start, h.end, np.arange(t), mean, lo, hi, area,
                               S.paired_t(area, p.level), float(ref.closure) if ref.closure < t else None))
    return out

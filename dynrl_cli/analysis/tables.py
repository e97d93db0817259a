"""The tables of ``dynrl plot``: the summary of adaptation metrics, the ranking, and their text."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynrl_cli.analysis import adaptation as A
from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis.common import DETECTORS, KINDS, MetricParams, _order
from dynrl_cli.analysis.groups import Group, varying_conditions
from dynrl_cli.analysis.loading import Results


def change_window(g: Group, p: MetricParams) -> tuple[int, int]:
    """Episodes [lo, hi) whose detections count as detections of ``g``'s change
    (:func:`dynrl_cli.analysis.metrics.change_window`), cut to the runs' length."""
    lo, hi = M.change_window(g.kind, g.start, g.duration, g.hold, p.window_post)
    return lo, min(hi, g.episodes)


@dataclass(frozen=True)
class RunScores:
    """Per-run detection scores of one group against the ground truth, shape (R,) each."""

    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray
    delay: np.ndarray
    precision_null: np.ndarray
    """The permutation null of the precision (:func:`metrics.permutation_null`), NaN where
    the snapshots do not bracket the window."""
    recall_null: np.ndarray
    visited: np.ndarray
    """States visited in the window (from the snapshots)."""
    null_exact: bool
    """Whether every null came from snapshots exactly at the window's two ends."""
    source: str
    """Where the delay came from: ``events``, ``snapshots`` (fallback), ``mixed`` or ``""``."""
    incomplete: int
    """Runs whose detection log overflowed inside the change window."""
    missing: int
    """Runs with neither a detection log nor snapshots."""


def detection_scores(res: Results, g: Group, p: MetricParams) -> RunScores:
    """Precision, recall, F1 and delay of every run of ``g`` (docs/metrics.md).

    From each run's detection log (snapshot array ``events``); a run whose snapshot file
    predates the log gets only the delay, approximated from its snapshots
    (:func:`dynrl_cli.analysis.metrics.detection_delay`). All NaN for a group without a
    change inside its runs.
    """
    n = len(g.run_keys)
    out = {k: np.full(n, np.nan) for k in ("precision", "recall", "f1", "delay", "pnull", "rnull", "visited")}

    def scores(source: str, incomplete: int, missing: int, exact: bool = False) -> RunScores:
        return RunScores(out["precision"], out["recall"], out["f1"], out["delay"], out["pnull"], out["rnull"],
                         out["visited"], exact, source, incomplete, missing)

    if not g.changes or g.start >= g.episodes:
        return scores("", 0, 0)
    aff = res.affected(g.kind, g.layout_path)
    window = change_window(g, p)
    sources: set[str] = set()
    incomplete = missing = 0
    exact = True
    for r, key in enumerate(g.run_keys):
        log = res.events(key)
        if log is not None:
            ev, dropped = log
            until = int(ev[-1, 0]) if dropped > 0 and len(ev) else None
            incomplete += int(until is not None and until < window[1])
            sc = M.score_detections(ev, aff, window, until)
            out["precision"][r], out["recall"][r], out["f1"][r] = sc.precision, sc.recall, sc.f1
            out["delay"][r] = sc.delay
            sources.add("events")
            vis = _visited_in(res.snapshot(key), window)
            if vis is not None and math.isfinite(sc.precision + sc.recall):
                inw = (ev[:, 0] >= window[0]) & (ev[:, 0] < window[1])
                det = np.zeros(aff.size, dtype=bool)
                det[ev[inw, 1]] = True
                out["pnull"][r], out["rnull"][r] = M.permutation_null(det, vis[0], aff)
                out["visited"][r] = float((vis[0] | det).sum())
                exact &= vis[1]
            elif vis is None:
                exact = False
            continue
        snap = res.snapshot(key)
        if snap is None:
            missing += 1
            continue
        out["delay"][r] = M.detection_delay(snap["episodes"], snap["detections"], aff,
                                            g.detections[r], g.start)
        sources.add("snapshots")
    source = "mixed" if len(sources) > 1 else next(iter(sources), "")
    return scores(source, incomplete, missing, exact and np.isfinite(out["visited"]).any())


def _visited_in(snap: dict[str, np.ndarray] | None, window: tuple[int, int]) -> tuple[np.ndarray, bool] | None:
    """(states visited in the window [lo, hi), exact): from the snapshot after episode
    lo - 1 (or the last before) and the one after hi - 1 (or the first after: then a
    superset, ``exact`` False); None when the snapshots do not bracket the window."""
    if snap is None:
        return None
    eps = np.asarray(snap["episodes"], dtype=np.int64)
    lo, hi = window
    a = np.nonzero(eps <= lo - 1)[0]
    b = np.nonzero(eps >= hi - 1)[0]
    if not a.size or not b.size:
        return None
    i, j = int(a[-1]), int(b[0])
    q = snap["q"]
    return M.visited_between(q[i], q[j]), bool(eps[i] == lo - 1 and eps[j] == hi - 1)


#: Summary metrics that carry a bootstrap interval (columns NAME, NAME_lo, NAME_hi).
INTERVAL_COLUMNS = ("steps_before", "peak", "recovery", "area", "area_vs_control", "area_window",
                    "area_window_vs_closed", "final_level", "entropy_final",
                    "false_detections", "false_alarm_rate", "detection_delay", "precision", "recall", "f1",
                    "precision_null", "recall_null", "precision_vs_null", "recall_vs_null", "truncated")


def summary_row(res: Results, g: Group, p: MetricParams, varying: Sequence[str],
                notes: list[str] | None = None, groups: Sequence[Group] = (),
                levels: dict[tuple[object, ...], A.RecoveryLevel] | None = None) -> dict[str, Any]:
    """One summary row: every metric of docs/metrics.md for one group.

    Args:
        groups: every group of the table (for the no-change control of ``g``).
        levels: the recovery level of each change block (:func:`adaptation.recovery_levels`);
            computed from ``groups`` when None.
    """
    w, s, e = p.smooth, g.start, g.end
    boot: dict[str, Any] = {"n_resamples": p.n_boot, "level": p.level, "seed": p.seed}
    changed = g.changes and s < g.episodes
    if levels is None:
        levels = A.recovery_levels(res, list(groups) or [g], p)
    lev = levels.get(A.block_key(g)) if changed else None
    ref = A.reference_of(res, g)
    ctl = A.control_of(g, groups)
    closed = A.closed_control_of(g, groups) if changed else None

    def pre(c: np.ndarray) -> np.ndarray:
        return M.pre_change_level(c, s, p.pre_window)

    # smoothing is linear: the mean of smoothed runs is the smoothed mean, so the runs are
    # smoothed once and every replicate is a weighted mean of them
    sm = M.smooth(g.steps, w) if changed else g.steps

    def peak(c: np.ndarray) -> np.ndarray:
        return M.peak_after(c, s)

    def recovery(c: np.ndarray) -> np.ndarray:
        assert lev is not None
        return M.recovery_episodes(c, e, lev.level, p.tol)

    nan = M.Interval(math.nan, math.nan, math.nan)
    # without a change every detection is a false one
    quiet = s if changed else g.episodes
    _, vs_ctl = A.run_area_vs_control(g, ctl) if changed else (None, np.array([]))
    stats = {
        "steps_before": M.bootstrap_curve_stat(g.steps, pre, **boot),
        "peak": M.bootstrap_curve_stat(sm, peak, **boot) if changed else nan,
        "recovery": M.bootstrap_curve_stat(sm, recovery, **boot) if lev is not None else nan,
        "area": M.bootstrap_mean(A.run_area(g, ref), **boot) if changed else nan,
        "area_vs_control": M.bootstrap_mean(vs_ctl, **boot) if changed else nan,
        "area_window": M.bootstrap_mean(A.run_area_window(g, ref, p.area_window), **boot) if changed else nan,
        "area_window_vs_closed": (M.bootstrap_mean(A.run_area_window_vs_closed(g, closed, ref, p.area_window)[1],
                                                   **boot) if changed else nan),
        "final_level": M.bootstrap_mean(A.run_final(g, p), **boot),
        "entropy_final": M.bootstrap_mean(M.final_level(g.entropy, p.tail), **boot),
        "false_detections": M.bootstrap_mean(M.false_detections(g.detections, quiet), **boot),
        "false_alarm_rate": M.bootstrap_mean(M.false_alarm_rate(g.detections, quiet), **boot),
    }
    sc = detection_scores(res, g, p)
    stats["detection_delay"] = M.bootstrap_mean(sc.delay, **boot)
    stats["precision"] = M.bootstrap_mean(sc.precision, **boot)
    stats["recall"] = M.bootstrap_mean(sc.recall, **boot)
    stats["f1"] = M.bootstrap_mean(sc.f1, **boot)
    stats["precision_null"] = M.bootstrap_mean(sc.precision_null, **boot)
    stats["recall_null"] = M.bootstrap_mean(sc.recall_null, **boot)
    # score minus its permutation null, per run; the interval is that of their mean
    stats["precision_vs_null"] = M.bootstrap_mean(sc.precision - sc.precision_null, **boot)
    stats["recall_vs_null"] = M.bootstrap_mean(sc.recall - sc.recall_null, **boot)
    stats["truncated"] = M.bootstrap_mean(M.truncated_episodes(g.truncated), **boot)
    what = f"{g.method} {g.detector} {g.change_label()}"
    if notes is not None and sc.source in ("snapshots", "mixed"):
        notes.append(f"{what}: some runs have no detection log in their snapshots (written before "
                     "it existed): their delay is the snapshot approximation, without precision/recall")
    if notes is not None and sc.incomplete:
        notes.append(f"{what}: the detection log of {sc.incomplete} run(s) overflowed inside the "
                     "change window: their precision, recall and F1 are left out")
    if notes is not None and sc.missing:
        notes.append(f"{what}: {sc.missing} run(s) have no snapshot file: no detection scores")

    row: dict[str, Any] = {"method": g.method, "detector": g.detector, "change_kind": g.kind,
                           "change_start": s, "change_duration": g.duration}
    row.update({n: v for n, v in g.condition if n in varying and n != "change_duration"})
    row.update({"runs": len(g.run_keys), "episodes": g.episodes, "smooth": w})
    for name in INTERVAL_COLUMNS:
        iv = stats[name]
        row[name], row[f"{name}_lo"], row[f"{name}_hi"] = iv.estimate, iv.lo, iv.hi
    mean_sm = sm.mean(0)
    row["peak_episode"] = float(M.peak_episode(mean_sm, s)) if changed else math.nan
    row["recovery_reference"] = lev.level if lev is not None else math.nan
    row["recovery_basis"] = lev.basis if lev is not None else ""
    row["optimal_before"] = ref.before
    row["optimal_after"] = ref.after if changed else math.nan
    row["closure_episode"] = float(ref.closure) if changed and ref.closure < g.episodes else math.nan
    row["control_runs"] = int(vs_ctl.size)
    row["closed_control"] = (("QL" if closed.detector == "none" else f"{closed.method} {closed.detector}")
                             if closed is not None else "")
    row["closed_level"] = (float(M.final_level(M.smooth(closed.steps.mean(0), p.smooth), p.tail))
                           if closed is not None else math.nan)
    row["closed_entropy"] = (float(M.final_level(M.smooth(closed.entropy.mean(0), p.smooth), p.tail))
                             if closed is not None else math.nan)
    row["area_window_episodes"] = p.area_window
    row["detected_runs"] = int(np.isfinite(sc.delay).sum())
    row["truncated_total"] = int(g.truncated.sum())
    row["real_steps"] = int(g.steps.sum())
    row["plan_updates"] = plan_updates_total(res, g)
    row["window_end"] = change_window(g, p)[1] if changed else math.nan
    row["affected_states"] = int(res.affected(g.kind, g.layout_path).sum()) if changed else 0
    row["delay_source"] = sc.source
    row["visited_states"] = float(np.nanmean(sc.visited)) if np.isfinite(sc.visited).any() else math.nan
    row["null_basis"] = ("" if not np.isfinite(sc.visited).any() else
                         "snapshots at the window's ends" if sc.null_exact else
                         "snapshots around the window (a superset of its visits)")
    return row


def plan_updates_total(res: Results, g: Group) -> float:
    """The planning updates of all runs of ``g`` (the ``plan_updates`` column summed over
    runs and episodes); NaN when a run file predates the column."""
    import pyarrow as pa

    try:
        got = res.curves(g.run_keys, g.episodes, ("plan_updates",))
    except (KeyError, pa.ArrowException):
        return math.nan
    return float(got["plan_updates"].sum())


def summarize(res: Results, groups: Sequence[Group], p: MetricParams,
              notes: list[str] | None = None, *, context: Sequence[Group] | None = None,
              varying: Sequence[str] | None = None, raw_notes: list[str] | None = None) -> list[dict[str, Any]]:
    """One row per group (method x detector x change kind x start x swept values).

    Args:
        context: the groups that give controls and recovery levels (default ``groups``).
        raw_notes: collect the per-group notes here unmerged (see :func:`merge_notes`)
            instead of adding them, merged, to ``notes``.
    """
    ctx = list(context) if context is not None else list(groups)
    vary = list(varying) if varying is not None else varying_conditions(groups)
    mine: list[str] = [] if raw_notes is None else raw_notes
    levels = A.recovery_levels(res, ctx, p)
    rows = [summary_row(res, g, p, vary, mine, ctx, levels) for g in groups]
    if notes is not None and raw_notes is None:
        notes.extend(merge_notes(mine))
    return rows


def merge_notes(raw: Sequence[str]) -> list[str]:
    """One note per kind of problem, naming (up to three of) the groups it concerns."""
    by_text: dict[str, list[str]] = {}
    for n in raw:
        what, _, text = n.partition(": ")
        by_text.setdefault(text, []).append(what)
    out = []
    for text, whats in by_text.items():
        shown = ", ".join(whats[:3]) + (f" and {len(whats) - 3} more" if len(whats) > 3 else "")
        out.append(f"{shown}: {text}")
    return out


#: The ranking's criteria: (summary column, higher is better).
RANKED = (("recovery", False), ("area", False), ("f1", True))


def ranking_rows(rows: Sequence[dict[str, Any]], varying: Sequence[str]) -> list[dict[str, Any]]:
    """Per change (kind, start, duration and swept values) the detectors ranked by the
    point estimates of recovery, area (lower is better) and F1 (higher is better).

    Ranks are competition ranks (1 = best, ties share a rank); a criterion that is
    undefined for a group (NaN) leaves its rank empty. Within a change, rows are in the
    order of their recovery rank, then area rank, then F1 rank. No-change groups are left out.
    """
    conds = [v for v in varying if v != "change_duration"]
    blocks: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        if r["change_kind"] == "none" or (r["change_kind"] in ("abrupt", "goal") and r["change_start"] == 0):
            continue  # controls: no change, or the changed room from episode 0
        key = (r["change_kind"], r["change_start"], r["change_duration"], *(r.get(c) for c in conds))
        blocks.setdefault(key, []).append(r)

    def block_order(k: tuple[Any, ...]) -> tuple[Any, ...]:
        return (_order(KINDS, k[0]), k[1], k[2], tuple(str(x) for x in k[3:]))

    out: list[dict[str, Any]] = []
    for key in sorted(blocks, key=block_order):
        rs = blocks[key]
        ranks = {m: M.rank([float(r[m]) for r in rs], hi) for m, hi in RANKED}
        block = []
        for i, r in enumerate(rs):
            row: dict[str, Any] = {"change_kind": key[0], "change_start": key[1], "change_duration": key[2]}
            row.update({c: r.get(c) for c in conds})
            row.update({"detector": r["detector"], "method": r["method"], "runs": r["runs"]})
            for m, _hi in RANKED:
                row[m], row[f"{m}_rank"] = r[m], float(ranks[m][i])
            for m in ("precision", "recall", "detection_delay", "false_alarm_rate"):
                row[m] = r[m]
            row["detected_runs"] = r["detected_runs"]
            block.append(row)

        def row_order(x: dict[str, Any]) -> tuple[Any, ...]:
            rk = tuple(math.inf if math.isnan(x[f"{m}_rank"]) else x[f"{m}_rank"] for m, _ in RANKED)
            return (*rk, _order(DETECTORS, x["detector"]))

        out += sorted(block, key=row_order)
    return out


def _align(table: list[list[str]], n_left: int) -> str:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(x.rjust(wd) if j >= n_left else x.ljust(wd)
                               for j, (x, wd) in enumerate(zip(row, widths, strict=True)))
                     for row in table)


def format_ranking(rows: Sequence[dict[str, Any]]) -> str:
    """Ranking rows as aligned text: ``estimate (#rank)`` per criterion."""
    if not rows:
        return "(no changes to rank)"
    return _align(*ranking_cells(rows))


def ranking_cells(rows: Sequence[dict[str, Any]]) -> tuple[list[list[str]], int]:
    """The cells of :func:`format_ranking` (header row first) and how many columns are labels."""
    ids = [k for k in rows[0] if k not in {"method", "runs", "detected_runs", "precision", "recall",
                                           "detection_delay", "false_alarm_rate"}
           and k not in {m for m, _ in RANKED} and not k.endswith("_rank")]
    if len({r["change_duration"] for r in rows}) == 1:
        ids.remove("change_duration")
    head = {"change_kind": "kind", "change_start": "start", "change_duration": "duration",
            "recovery": "recovery (episodes)", "area": "area (steps x ep.)", "f1": "F1"}

    def cell(r: dict[str, Any], m: str) -> str:
        rk = r[f"{m}_rank"]
        return f"{_num(r[m])} (#{rk:.0f})" if not math.isnan(rk) else "-"

    table = [[head.get(k, k) for k in ids] + [head[m] for m, _ in RANKED]]
    table += [[str(r[k]) for k in ids] + [cell(r, m) for m, _ in RANKED] for r in rows]
    return table, len(ids)


def format_table(rows: Sequence[dict[str, Any]], metrics: Sequence[str]) -> str:
    """Summary rows as aligned text: the group columns, then ``estimate [lo, hi]`` per metric."""
    if not rows:
        return "(no groups)"
    return _align(*table_cells(rows, metrics))


def table_cells(rows: Sequence[dict[str, Any]], metrics: Sequence[str]) -> tuple[list[list[str]], int]:
    """The cells of :func:`format_table` (header row first) and how many columns are labels."""
    skip = {"change_duration", "episodes", "smooth", "truncated_total", "peak_episode", "detected_runs",
            "recovery_reference", "recovery_basis", "optimal_before", "optimal_after", "closure_episode",
            "control_runs", "window_end", "affected_states", "delay_source", "closed_control",
            "closed_level", "closed_entropy", "area_window_episodes", "visited_states", "null_basis",
            "real_steps", "plan_updates"}  # compute, in summary.csv; not a label of the printed tables
    ids = [k for k in rows[0] if k not in skip and k not in INTERVAL_COLUMNS
           and not k.endswith(("_lo", "_hi"))]
    keys = ids + list(metrics)

    def cell(r: dict[str, Any], k: str) -> str:
        v = r[k]
        if k in INTERVAL_COLUMNS:
            if isinstance(v, float) and math.isnan(v):
                return "-"
            return f"{_num(v)} [{_num(r[k + '_lo'])}, {_num(r[k + '_hi'])}]"
        if k == "detected_runs":
            return f"{v}/{r['runs']}"
        return _num(v) if isinstance(v, float) else str(v)

    head = {"change_kind": "kind", "change_start": "start", "steps_before": "steps before",
            "false_detections": "false detections", "false_alarm_rate": "false alarms / 1000 ep.",
            "detection_delay": "delay (episodes)", "detected_runs": "detected",
            "recovery": "recovery (episodes)", "area": "area (steps x ep.)", "f1": "F1",
            "area_window": "area, closure + window", "area_window_vs_closed": "vs changed room from 0",
            "entropy_final": "final entropy", "precision_vs_null": "precision - null",
            "recall_vs_null": "recall - null"}
    table = [[head.get(k, k) for k in keys]] + [[cell(r, k) for k in keys] for r in rows]
    return table, len(ids)


def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == math.inf:
        return "never"
    a = abs(v)
    return f"{v:.0f}" if a >= 1000 else f"{v:.1f}" if a >= 10 else f"{v:.2f}"


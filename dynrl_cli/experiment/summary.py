"""The short summary ``dynrl run`` prints: per method and change start, the mean steps per
episode in the 100 episodes before and after the change, and a few totals (the agent's
real steps and the planning updates it made from its model)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

from dynrl_cli.experiment import arrays


def summarize(table: pa.Table, window: int = 100) -> list[dict[str, Any]]:
    """One row per (method, change_kind, change_start): means over runs and episodes.

    ``steps_before`` covers episodes [start - window, start); ``steps_after_start``
    [start, start + window); ``steps_after_end`` [end, end + window) with
    end = start + duration, the first episodes with the wall in its final place (cut at
    the last episode). Each is NaN where the run has no such episodes.
    """
    rows = []
    cols = {n: arrays.to_numpy(table.column(n)) for n in
            ("method", "change_kind", "change_start", "change_duration", "seed", "episode",
             "steps", "detections", "truncated")}
    plan = (arrays.to_numpy(table.column("plan_updates")) if "plan_updates" in table.column_names
            else np.zeros(len(cols["steps"]), dtype=np.int64))  # tables before the column
    keys = sorted({(m, k, int(s), int(d)) for m, k, s, d in zip(
        cols["method"], cols["change_kind"], cols["change_start"], cols["change_duration"],
        strict=True)})
    for method, kind, start, dur in keys:
        sel = ((cols["method"] == method) & (cols["change_kind"] == kind)
               & (cols["change_start"] == start) & (cols["change_duration"] == dur))
        ep = cols["episode"][sel]
        steps = cols["steps"][sel].astype(float)

        def mean_in(lo: int, hi: int, ep: np.ndarray = ep, steps: np.ndarray = steps) -> float:
            m = (ep >= lo) & (ep < hi)
            return float(steps[m].mean()) if m.any() else float("nan")

        rows.append({
            "method": method, "change_kind": kind, "change_start": start,
            "runs": int(len(np.unique(cols["seed"][sel]))),
            "episodes": int(ep.max()) + 1,
            "steps_before": mean_in(start - window, start),
            "steps_after_start": mean_in(start, start + window),
            "steps_after_end": mean_in(start + dur, start + dur + window),
            "steps_last": mean_in(int(ep.max()) + 1 - window, int(ep.max()) + 1),
            "detections_per_run": float(cols["detections"][sel].sum()
                                        / max(1, len(np.unique(cols["seed"][sel])))),
            "truncated": int(cols["truncated"][sel].sum()),
            "total_steps": int(steps.sum()),
            "plan_updates": int(plan[sel].sum()),
        })
    return rows


def format_summary(rows: list[dict[str, Any]], window: int = 100) -> str:
    head = (f"{'method':<6} {'change':<7} {'start':>6} {'runs':>4} "
            f"{'before':>8} {'after start':>11} {'after end':>9} "
            f"{'last':>8} {'det/run':>8} {'trunc':>6} {'agent steps':>12} {'plan updates':>13}")
    lines = [f"mean steps per episode over runs, in windows of {window} episodes:", head]
    for r in rows:
        lines.append(
            f"{r['method']:<6} {r['change_kind']:<7} {r['change_start']:>6} {r['runs']:>4} "
            f"{r['steps_before']:>8.1f} {r['steps_after_start']:>11.1f} "
            f"{r['steps_after_end']:>9.1f} {r['steps_last']:>8.1f} "
            f"{r['detections_per_run']:>8.1f} {r['truncated']:>6} {r['total_steps']:>12,} "
            f"{r['plan_updates']:>13,}")
    return "\n".join(lines)


def total_steps(table: pa.Table) -> int:
    return int(arrays.to_numpy(table.column("steps")).sum())

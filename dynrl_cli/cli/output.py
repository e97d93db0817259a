"""What ``dynrl run`` and ``dynrl sweep`` print: rich tables, or JSON with ``--json``.

Kept apart from the command modules so they stay thin wiring. Tables go to
stdout; warnings (``warning: ...``) to stderr.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

if TYPE_CHECKING:
    from rich.table import Table

    from dynrl_cli.api import RunOutcome, SweepOutcome
    from dynrl_cli.experiment.sweep import Sweep

WINDOW = 100
SUMMARY_COLUMNS = ["run_key", "method", "change_kind", "change_start", "change_duration", "seed",
                   "episode", "steps", "detections", "truncated", "plan_updates"]


def _num(v: Any) -> Any:
    """A JSON-safe number: NaN and infinities become null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _fmt(v: Any, spec: str = ".1f") -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else format(v, spec)
    if isinstance(v, int):
        return f"{v:,}"
    return str(v)


def _print_table(table: Table) -> None:
    from rich.console import Console

    Console(soft_wrap=False, width=max(120, Console().width)).print(table)


def run_summary(outcome: RunOutcome, json_out: bool) -> None:
    """The summary of ``dynrl run``: a table per (method, change), or JSON."""
    from dynrl_cli.experiment import store
    from dynrl_cli.experiment.summary import summarize

    rows = summarize(store.read_results(outcome.out, SUMMARY_COLUMNS), WINDOW)
    rate = outcome.steps / max(1e-9, outcome.seconds)
    if json_out:
        typer.echo(json.dumps({
            "out": str(outcome.out), "config_hash": outcome.prepared.hash,
            "runs": outcome.runs_total, "runs_already_done": outcome.runs_done_before,
            "agent_steps": outcome.steps, "seconds": round(outcome.seconds, 3),
            "steps_per_s": round(rate, 1), "window": WINDOW,
            "summary": [{k: _num(v) for k, v in r.items()} for r in rows]}, indent=2))
        return
    from rich.table import Table

    t = Table(title=f"mean steps per episode over runs, in windows of {WINDOW} episodes",
              title_justify="left")
    for name in ("method", "change", "start", "runs", "before", "after start", "after end",
                 "last", "det/run", "trunc", "agent steps", "plan updates"):
        t.add_column(name, justify="left" if name in ("method", "change") else "right")
    for r in rows:
        t.add_row(r["method"], r["change_kind"], str(r["change_start"]), str(r["runs"]),
                  _fmt(r["steps_before"]), _fmt(r["steps_after_start"]),
                  _fmt(r["steps_after_end"]), _fmt(r["steps_last"]),
                  _fmt(r["detections_per_run"]), str(r["truncated"]), f"{r['total_steps']:,}",
                  f"{r['plan_updates']:,}")
    _print_table(t)
    if outcome.steps:
        typer.echo(f"{outcome.steps:,} agent steps in {outcome.seconds:.1f} s ({rate:,.0f}/s); "
                   f"results in {outcome.out}")
    else:
        typer.echo(f"results in {outcome.out}")


def sweep_points(sw: Sweep, out: Path) -> tuple[list[dict[str, Any]], int]:
    """One row per grid point: its swept values and the means of :func:`summarize`.

    Reads one point's runs at a time (only the columns it needs), so the memory it takes
    does not grow with the size of the sweep. Returns the rows and the table rows read.
    """
    from dynrl_cli.experiment import store
    from dynrl_cli.experiment.summary import summarize

    rows = []
    n_rows = 0
    for p in sw.points:
        try:
            sub = store.read_results(out, SUMMARY_COLUMNS, pattern=f"{p.prepared.hash}-s*")
        except FileNotFoundError:
            continue
        n_rows += sub.num_rows
        r = summarize(sub, WINDOW)[0]
        rows.append({"values": dict(p.values), "config_hash": p.prepared.hash, **r})
    return rows, n_rows


def sweep_summary(outcome: SweepOutcome, json_out: bool) -> None:
    """The summary of ``dynrl sweep``: a table of grid points, or JSON."""
    sw = outcome.sweep
    rows, n_rows = sweep_points(sw, outcome.out)
    rate = outcome.steps / max(1e-9, outcome.seconds)
    if json_out:
        typer.echo(json.dumps({
            "out": str(outcome.out), "sweep": sw.name, "sweep_hash": sw.hash,
            "runs": outcome.runs_total, "rows": n_rows, "agent_steps": outcome.steps,
            "seconds": round(outcome.seconds, 3), "steps_per_s": round(rate, 1),
            "window": WINDOW,
            "points": [{k: _num(v) for k, v in r.items()} for r in rows]}, indent=2, default=str))
        return
    from rich.table import Table

    t = Table(title=f"mean steps per episode over runs, in windows of {WINDOW} episodes",
              title_justify="left")
    t.add_column("point")
    for name in ("runs", "before", "after end", "last", "det/run", "trunc"):
        t.add_column(name, justify="right")
    for r in rows:
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in r["values"].items()) or "(base)"
        t.add_row(label, str(r["runs"]), _fmt(r["steps_before"]), _fmt(r["steps_after_end"]),
                  _fmt(r["steps_last"]), _fmt(r["detections_per_run"]), str(r["truncated"]))
    _print_table(t)
    head = f"{outcome.steps:,} agent steps in {outcome.seconds:.1f} s ({rate:,.0f}/s); " \
        if outcome.steps else ""
    typer.echo(f"{head}{outcome.runs_total} runs, {n_rows:,} rows in {outcome.out}")

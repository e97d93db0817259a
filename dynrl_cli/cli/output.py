"""What ``dynrl run`` and ``dynrl sweep`` print: rich tables, or JSON with ``--json``.

Kept apart from the command modules so they stay thin wiring. Tables go to
stdout; warnings (``warning: ...``) to stderr.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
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


def _plain(v: Any) -> Any:
    """``v`` with every NaN or infinite float (nested in lists and dicts) as None."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, str):  # a numpy scalar
        v = v.item()
    return _num(v)


def print_json(data: Any) -> None:
    """``data`` as JSON on stdout (NaN and infinities as null; other objects as strings)."""
    typer.echo(json.dumps(_plain(data), indent=2, default=str, allow_nan=False))


def _fmt(v: Any, spec: str = ".1f") -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else format(v, spec)
    if isinstance(v, int):
        return f"{v:,}"
    return str(v)


def console(err: bool = False) -> Any:
    """A rich console on stdout (or stderr) as wide as the terminal: ``COLUMNS`` when set,
    else the terminal's width, else 80 (a pipe or a file); ``--json`` is for machines."""
    import sys

    from rich.console import Console

    return Console(file=sys.stderr if err else sys.stdout, soft_wrap=False, highlight=False)


def _print_table(table: Table) -> None:
    console().print(table)


def say(text: str, err: bool = False) -> None:
    """A line (or paragraph) of plain text, wrapped at the terminal's width between words;
    no markup is interpreted."""
    from rich.text import Text

    console(err).print(Text(text))


def cells_table(table: list[list[str]], n_left: int, title: str | None = None,
                columns: Sequence[int] | None = None) -> Table:
    """A rich table from a header row and rows of strings: the first ``n_left`` columns
    left-aligned (labels), the others right-aligned (numbers); ``columns`` picks the
    columns to show (default all)."""
    from rich import box
    from rich.table import Table

    cols = list(range(len(table[0]))) if columns is None else list(columns)
    t = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
    for j in cols:
        t.add_column(table[0][j], justify="left" if j < n_left else "right", overflow="fold")
    for row in table[1:]:
        t.add_row(*(row[j] for j in cols))
    return t


def print_cells(table: list[list[str]], n_left: int, title: str | None = None) -> None:
    """Print :func:`cells_table` within the terminal's width: when all its columns do not
    fit, an interval ``x [lo, hi]`` goes on two lines, and then the value columns are
    split over several tables, each with the label columns."""
    out = console()
    width = out.width

    def fits(cells: list[list[str]], cols: Sequence[int]) -> bool:
        wide = out.options.update_width(100_000)  # the table's natural width, not capped at ours
        return bool(out.measure(cells_table(cells, n_left, None, cols), options=wide).maximum <= width)

    every = list(range(len(table[0])))
    if fits(table, every):
        out.print(cells_table(table, n_left, title))
        return
    table = [table[0]] + [[c.replace(" [", "\n[", 1) for c in row] for row in table[1:]]
    labels, chunks = every[:n_left], list[list[int]]()
    for j in every[n_left:]:
        if chunks and fits(table, labels + chunks[-1] + [j]):
            chunks[-1].append(j)
        else:
            chunks.append([j])
    for i, chunk in enumerate(chunks):
        out.print(cells_table(table, n_left, title if i == 0 else None, labels + chunk))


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
    cells = [["method", "change", "start", "runs", "before", "after\nstart", "after\nend", "last",
              "det/\nrun", "trunc", "agent\nsteps", "plan\nupdates"]]
    for r in rows:
        cells.append([r["method"], r["change_kind"], str(r["change_start"]), str(r["runs"]),
                      _fmt(r["steps_before"]), _fmt(r["steps_after_start"]), _fmt(r["steps_after_end"]),
                      _fmt(r["steps_last"]), _fmt(r["detections_per_run"]), str(r["truncated"]),
                      f"{r['total_steps']:,}", f"{r['plan_updates']:,}"])
    print_cells(cells, 2, title=f"mean steps per episode over runs, in windows of {WINDOW} episodes")
    for line in _no_detection_lines(rows):
        say(line)
    if outcome.steps:
        say(f"{outcome.steps:,} agent steps in {outcome.seconds:.1f} s ({rate:,.0f}/s); "
            f"results in {outcome.out}")
    else:
        say(f"results in {outcome.out}")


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
    from rich import box
    from rich.table import Table

    t = Table(title=f"mean steps per episode over runs, in windows of {WINDOW} episodes",
              title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
    t.add_column("point")
    for name in ("runs", "before", "after end", "last", "det/run", "trunc"):
        t.add_column(name, justify="right")
    for r in rows:
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in r["values"].items()) or "(base)"
        t.add_row(label, str(r["runs"]), _fmt(r["steps_before"]), _fmt(r["steps_after_end"]),
                  _fmt(r["steps_last"]), _fmt(r["detections_per_run"]), str(r["truncated"]))
    _print_table(t)
    for line in _pd_minus_ql_lines(rows) + _no_detection_lines(rows):
        say(line)
    head = f"{outcome.steps:,} agent steps in {outcome.seconds:.1f} s ({rate:,.0f}/s); " \
        if outcome.steps else ""
    say(f"{head}{outcome.runs_total} runs, {n_rows:,} rows in {outcome.out}")


def _no_detection_lines(rows: list[dict[str, Any]]) -> list[str]:
    """A plain sentence for the PD rows that made no detection: their runs are QL's."""
    none = [r for r in rows if r.get("method") == "PD" and r.get("detections_per_run") == 0
            and r.get("runs")]
    if not none:
        return []
    where = "" if len(none) == len(rows) or len(none) == 1 else f" ({len(none)} of its rows)"
    return [f"PD made no detection{where}: its Q-values were never reset, so its runs are exactly "
            "QL's; a change in the episodes run (change.start_episode) and more episodes after it "
            "give the detector something to see"]


def _pd_minus_ql_lines(rows: list[dict[str, Any]]) -> list[str]:
    """For each PD point with a QL point that differs only in the method: PD - QL of the
    mean steps per episode after the change ends and over the last window."""
    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        return tuple(sorted((k, str(v)) for k, v in r["values"].items() if k != "agent.method"))

    ql = {key(r): r for r in rows if r.get("method") == "QL"}
    out = []
    for r in rows:
        q = ql.get(key(r))
        if r.get("method") != "PD" or q is None:
            continue
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in r["values"].items()
                          if k != "agent.method") or "(base)"
        parts = []
        for col, name in (("steps_after_end", "after the change"), ("steps_last", "last")):
            a, b = r.get(col), q.get(col)
            if isinstance(a, float) and isinstance(b, float) and not (math.isnan(a) or math.isnan(b)):
                parts.append(f"{name} {a - b:+.1f}")
        if parts:
            where = "" if label == "(base)" else f", {label}"
            out.append(f"PD - QL{where}: {', '.join(parts)} steps per episode "
                       f"({_fmt(r['detections_per_run'])} detections per PD run)")
    return out

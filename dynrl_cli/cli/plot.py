"""``dynrl plot``: the paper's figures, the adaptation metrics and the classification.

Thin: loads the results, calls :mod:`dynrl_cli.analysis.report` and
:mod:`dynrl_cli.analysis.figures`, saves the files, prints the tables.
"""

from __future__ import annotations

import csv
import gc
import math
import os
from collections.abc import Sequence
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from dynrl_cli.cli.common import fail, os_error


class Format(StrEnum):
    png = "png"
    pdf = "pdf"
    svg = "svg"


def _cell(v: Any) -> str:
    if isinstance(v, float | int) and not isinstance(v, bool):
        if isinstance(v, float) and math.isnan(v):
            return ""
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    return str(v)


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Rows as CSV (NaN as an empty cell, not recovered as ``inf``)."""
    from dynrl_cli.experiment.store import write_text

    if not rows:
        write_text("", path)
        return
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(v) for k, v in r.items()})
    write_text(buf.getvalue(), path)


def plot(
    results: Annotated[Path, typer.Argument(
        metavar="DIR", help="Results folder written by dynrl run or dynrl sweep.", show_default=False)],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", metavar="FIGDIR", help="Where figures and tables go (default: DIR/figures).")] = None,
    smooth: Annotated[int, typer.Option(
        "--smooth", min=1, help="Moving-average window in episodes for curves and metrics.")] = 25,
    fmt: Annotated[Format, typer.Option("--format", help="Figure file format.")] = Format.png,
    log_y: Annotated[bool, typer.Option("--log-y", help="Log-scale y axis for the steps figures.")] = False,
    control: Annotated[list[Path] | None, typer.Option(
        "--control", metavar="DIR2",
        help="Another results folder read with DIR (e.g. its no-change runs); repeatable.")] = None,
    param: Annotated[list[str] | None, typer.Option(
        "--param", "-p", metavar="GROUP.NAME=VALUE",
        help="Override a metric or classification parameter (see docs/metrics.md), "
             "e.g. metric.tol=0.2 or classify.rise_k=8.")] = None,
    dpi: Annotated[int, typer.Option("--dpi", min=10, max=1200, help="Resolution of the figures.")] = 150,
    json_out: Annotated[bool, typer.Option("--json", help="Print the tables as JSON instead.")] = False,
) -> None:
    """Draw the paper's figures, the adaptation metrics and the classification.

    Writes to FIGDIR the figures fig1_layout, fig2_steps_ql, fig3_steps_pd,
    fig4_detections_pd, fig5_paired_pd_ql, policy_* and entropy_*, and the tables
    summary.csv (adaptation metrics against references common to every method,
    detection scores against the ground-truth affected states), paired.csv
    (every method minus QL on the same change, paired by seed, with intervals,
    p-values and their Holm adjustment), ranking.csv (detectors ranked per
    change) and classification.csv (all printed). --control adds another
    folder's runs, e.g. the no-change sweep. Runs are grouped by method, detector, change kind and change
    start, and by any swept value. A table with other detectors or several kinds
    of change also gets steps_*, detections_* and compare_* figures.
    Definitions: docs/metrics.md.

    Example:

        dynrl plot results/pd-3e2fa9501fdb --smooth 50 --log-y --format pdf
    """
    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.config import ConfigError, checked_path

    try:  # before anything is read or written
        figdir = checked_path(out) if out is not None else results / "figures"
    except ConfigError as exc:
        fail(str(exc))
    try:
        mp, cp = report.parse_params(param or [], report.MetricParams(smooth=smooth), ClassifyParams())
        res = report.load_results(results, control or [])
    except report.ResultsError as exc:
        fail(str(exc))
    try:
        figdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"cannot create {figdir}: {exc.strerror or exc}")
    if not os.access(figdir, os.W_OK | os.X_OK):
        fail(f"cannot write in {figdir}: permission denied (give another --out)")
    from dynrl_cli.experiment.store import ResultsReadError

    try:
        _draw(res, figdir, fmt, log_y, mp, cp, dpi, json_out)
    except (ResultsReadError, report.ResultsError) as exc:  # a damaged snapshot file
        fail(str(exc))
    except OSError as exc:
        fail(os_error(exc, runs=False))


def _draw(res: Any, figdir: Path, fmt: Format, log_y: bool, mp: Any, cp: Any, dpi: int = 150,
          json_out: bool = False) -> None:
    from dynrl_cli.analysis.pipeline import Saver, plot_all

    notes = list(res.notes)
    save = Saver(figdir, fmt.value, dpi)
    written = save.written

    from dynrl_cli.analysis.common import one_blas_thread

    one_blas_thread()  # small products only: BLAS threads would just spin
    gc.freeze()  # the libraries' objects: never garbage, so the collections above skip them
    t = plot_all(res, mp, cp, log_y, save, notes)
    groups, varying, rows, ranking, prows, crows = (t.groups, t.varying, t.summary, t.ranking, t.paired,
                                                    t.classification)
    for stem, data in (("summary.csv", rows), ("ranking.csv", ranking), ("paired.csv", prows),
                       ("classification.csv", crows)):
        write_csv(data, figdir / stem)
        written.append(stem)
    for method in ("QL", "PD"):
        if not any(g.method == method for g in groups):
            notes.append(f"no {method} runs: its steps figure is not drawn")
    from dynrl_cli.cli.output import say

    for n in notes:
        say(f"note: {n}", err=True)
    few = [r for r in rows if isinstance(r.get("runs"), int) and r["runs"] < 5]
    if few:
        say(f"warning: {len(few)} of {len(rows)} groups have fewer than 5 runs (down to "
            f"{min(r['runs'] for r in few)}): their bootstrap intervals say little; use more seeds", err=True)
    if json_out:
        from dynrl_cli.cli.output import print_json

        print_json({"summary": rows, "ranking": ranking, "paired": prows, "classification": crows,
                    "files": [str(figdir / w) for w in written]})
        return
    _print_report(rows, ranking, prows, crows, varying, mp)
    say(f"{len(written)} files in {figdir}: {', '.join(written)}")


def _print_report(rows: Sequence[dict[str, Any]], ranking: Sequence[dict[str, Any]],
                  prows: Sequence[dict[str, Any]], crows: Sequence[dict[str, Any]],
                  varying: Sequence[str], mp: Any) -> None:
    """The tables ``dynrl plot`` prints, as rich tables as wide as the terminal."""
    from dynrl_cli.analysis.tables import ranking_cells, table_cells
    from dynrl_cli.cli.output import print_cells, say

    if rows:
        say(f"adaptation metrics (mean over runs, {mp.level:.0%} bootstrap interval over runs, "
            f"{mp.n_boot} resamples; smoothing {mp.smooth} episodes):")
        for metrics in (("steps_before", "peak", "recovery", "area", "area_vs_control", "final_level",
                         "truncated"),
                        ("false_detections", "false_alarm_rate", "detection_delay", "detected_runs"),
                        ("area_window", "area_window_vs_closed", "entropy_final"),
                        ("precision", "precision_vs_null", "recall", "recall_vs_null", "f1")):
            print_cells(*table_cells(rows, metrics))
        say("(vs_null: the score minus its permutation null, the detected states placed at random among "
            "the states visited in the change window)")
    else:
        say("(no groups)")
    say("paired differences from QL (mean over common seeds, "
        f"{mp.level:.0%} interval; area against the optimum, recovery against one level per change):")
    sel = [r for r in prows if r["metric"] in ("area", "area_vs_control", "recovery", "final_level")]
    if sel:
        from dynrl_cli.analysis.tables import _num

        m = sel[0]["comparisons"]
        cells = [["method", "change", "metric", "difference [interval]", "seeds", "p", "Holm p", "verdict"]]
        for r in sel:
            who = r["method"] if r["detector"] in ("macd", "none") else f"{r['method']} {r['detector']}"
            cells.append([f"{who} - {r['baseline']}", f"{r['change_kind']} {r['change_start']}", r["metric"],
                          f"{_num(r['diff'])} [{_num(r['diff_lo'])}, {_num(r['diff_hi'])}]",
                          f"{r['pairs']}", f"{r['p']:.3g}", f"{r['p_holm']:.3g}", str(r["verdict"])])
        print_cells(cells, 3, title=f"{m} comparisons in paired.csv; p: two-sided, paired by "
                                              f"seed ({sel[0]['interval']}); Holm: adjusted over all {m}")
    else:
        say("(no paired comparisons: needs QL and another method on the same change)")
    say("ranking per change (#1 = best; recovery and area: lower is better, F1: higher):")
    if ranking:
        print_cells(*ranking_cells(ranking))
    else:
        say("(no changes to rank)")
    say("classification (the paper's section 4):")
    print_cells(_classification_cells(crows, varying), 3)


def _classification_cells(rows: Sequence[dict[str, Any]], varying: Sequence[str]) -> list[list[str]]:
    paper = all((r["method"], r["detector"]) in (("QL", "none"), ("PD", "macd")) for r in rows)
    conds = [k for k in varying if any(k in r for r in rows)]
    cells = [["method", "change", "start", *conds, "type", "first rise", "entropy over", "phases from"]]
    for r in rows:
        who = str(r["method"]) if paper or r["detector"] == "none" else f"{r['method']} {r['detector']}"
        cells.append([who, str(r["change_kind"]), str(r["change_start"]), *(str(r.get(k, "")) for k in conds),
                      str(r["type"]), "" if math.isnan(r["t_ec"]) else f"{r['t_ec']:.0f}",
                      f"{r['entropy_basis']} states", str(r["phase_reference"])])
    return cells

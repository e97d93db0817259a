"""``dynrl findings``: the paper's five findings as a matrix, one row per variant."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer


def findings(
    dirs: Annotated[list[Path], typer.Argument(help="Results folders (a sweep and its no-change control).")],
    by: Annotated[str | None, typer.Option(
        "--by", help="Column(s) naming the variants, comma-separated (e.g. variant,detector); "
                     "default: 'variant' when present.")] = None,
    reference: Annotated[str, typer.Option(
        "--reference", metavar="VARIANT",
        help="Variant whose QL runs serve the variants without QL runs of their own (same change "
             "kind, start and duration); '' for none.")] = "ql",
    out: Annotated[str | None, typer.Option("--out", "-o", metavar="CSV", help="Write the matrix as CSV.")] = None,
    window: Annotated[int, typer.Option("--window", min=1,
                                        help="Episodes after the change start that measure influence.")] = 1000,
    holm: Annotated[bool, typer.Option("--holm/--no-holm", help="Holm-adjust the p-values over every "
                                                                "comparison of the matrix (at each window).")] = True,
    windows: Annotated[str, typer.Option(
        "--windows", metavar="LIST",
        help="Other influence windows (episodes after t_ES, comma-separated; 'end': to the last "
             "episode) over which findings 1 and 2 are also judged; '' for none.")] = "200,500,1000,2000,end",
    alpha: Annotated[float, typer.Option("--alpha", min=1e-6, max=0.5,
                                         help="Significance level of each comparison.")] = 0.05,
    json_out: Annotated[bool, typer.Option("--json", help="Print the matrix and the PD - QL rows as JSON.")]
    = False,
) -> None:
    """The paper's five findings (its section 5) as verdicts, with the numbers behind them.

    Reads one or more results folders as one table (a study sweep and its no-change
    control, for example) and prints, per variant, whether each finding holds, partly
    holds or does not, with its number, and per change start PD's influence minus
    QL's paired by seed with its t interval. Each comparison is a two-sided paired
    t-test at --alpha, Holm-adjusted over the matrix (--no-holm: not); the matrix
    says how many it makes. Influence is the excess steps per episode over QL's
    no-change run of the same seed, for every method. Findings 1 and 2 rest on
    --window and are also judged over --windows: a cell names the windows where
    the verdict differs, and --out writes every windowed comparison (difference,
    interval, p) to NAME_windows.csv beside the matrix. A variant of several change
    kinds is split by kind; a variant without QL runs (a reaction sweep's rows) is
    compared with the QL runs of --reference, from any of the folders (column
    ql_from); a variant of Dyna-Q alone is compared as PD is. The definitions are in
    docs/fidelity.md.

    Example:

        dynrl findings results/study results/study-control --out docs/findings.csv

        dynrl findings results/react-reactions results/react-baselines --by variant,detector
    """
    import pandas as pd

    from dynrl_cli.analysis.findings import matrix_rows, pd_minus_ql_rows
    from dynrl_cli.analysis.findings_runs import END, ResultsInputError, read_folders, window_name
    from dynrl_cli.cli.common import fail, file_problem, os_error
    from dynrl_cli.experiment.store import write_text

    out_p = None if out is None else Path(out)
    if out is not None:  # before any work
        problem = file_problem(out, "matrix.csv")
        if problem:
            fail(f"--out {out}: {problem}")
    ws: list[int] = []
    for w in (x.strip() for x in windows.split(",")):
        if not w:
            continue
        if w == "end":
            ws.append(END)
        elif w.isdigit() and int(w) > 0:
            ws.append(int(w))
        else:
            fail(f"--windows: {w!r} is not a positive number of episodes or 'end'")
    try:
        variants, _ = read_folders(dirs, by, [window, *ws], reference)
    except ResultsInputError as exc:
        fail(str(exc))
    per_window: list[dict[str, Any]] = []
    m = pd.DataFrame(matrix_rows(variants, window, alpha=alpha, holm_adjust=holm, windows=ws,
                                 windowed=per_window))
    if out is not None:
        try:
            write_text(m.to_csv(index=False), out_p)  # type: ignore[arg-type]
            if per_window:
                assert out_p is not None
                write_text(pd.DataFrame(per_window).to_csv(index=False),
                           out_p.with_name(out_p.stem + "_windows.csv"))
        except OSError as exc:
            fail(os_error(exc, runs=False))
    from dynrl_cli.cli.output import console, print_json, say

    diffs = [{"variant": name, **r} for name, runs in variants for r in pd_minus_ql_rows(runs, window)]
    if json_out:
        print_json({"matrix": m.to_dict(orient="records"), "pd_minus_ql": diffs, "window": window,
                    "alpha": alpha, "holm": holm, "per_window": per_window})
        return
    _print_matrix(m, console())
    total = int(m.comparisons_total.iloc[0]) if len(m) else 0
    say(f"{total} comparisons in the matrix, each a two-sided t-test (paired by seed where the "
        f"seeds are shared) at p < {alpha:g}" + (", Holm-adjusted over all of them" if holm else
                                             "; --holm adjusts for their number"))
    if per_window and len({r["window"] for r in per_window}) > 1:
        say("findings 1 and 2 by influence window (difference expected > 0, steps per episode, "
            "95% t interval, p" + (", Holm p at that window" if holm else "") + "):")
        for r in per_window:
            mark = " (the verdict rests on this window)" if r["rests_on"] else ""
            say(f"  {r['variant']} {r['finding']} window {r['window']}: {r['comparison']}: "
                f"{r['diff']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] ({r['relative']:+.1%}), p {r['p']:.2g}"
                + (f", Holm {r['p_holm']:.2g}" if holm else "") + f" -> {r['verdict']}{mark}")
    say(f"PD - QL influence (excess steps per episode over QL's no-change run, {window_name(window)} "
        "episodes), paired by seed, 95% t interval:")
    from rich import box
    from rich.table import Table

    t = Table(box=box.SIMPLE_HEAD, pad_edge=False)
    for name, right in (("variant", False), ("start", True), ("PD - QL", True), ("interval", True),
                        ("seeds", True), ("p", True)):
        t.add_column(name, justify="right" if right else "left", overflow="fold")
    for r in diffs:
        who = "" if r["method"] == "PD" else f" ({r['method']})"
        t.add_row(f"{r['variant']}{who}", str(r["change_start"]), f"{r['pd_minus_ql']:+.2f}",
                  f"[{r['lo']:+.2f}, {r['hi']:+.2f}]", str(r["pairs"]), f"{r['p']:.3g}")
    console().print(t)


def _print_matrix(m: Any, out: Any) -> None:
    """The findings matrix as one table per variant (finding, verdict and number), so that
    it fits any terminal; the columns the CSV has besides the findings go in its title."""
    from rich import box
    from rich.table import Table

    meta = {"variant", "holds", "comparisons", "comparisons_total", "ql_from", "criterion"}
    for row in m.to_dict(orient="records"):
        extra = f"; QL runs from {row['ql_from']}" if row.get("ql_from") else ""
        t = Table(title=f"{row['variant']}: {row['holds']} findings hold ({row['comparisons']} comparisons, "
                        f"{row['criterion']}{extra})", title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
        t.add_column("finding", overflow="fold")
        t.add_column("verdict: number", overflow="fold")
        for k, v in row.items():
            if k not in meta:
                t.add_row(str(k), str(v))
        out.print(t)

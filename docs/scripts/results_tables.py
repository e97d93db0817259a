"""The tables of docs/results.md and docs/fidelity.md, generated from the committed CSVs.

Each generated table sits between two markers in its page,

    <!-- generated: NAME -->
    ...
    <!-- end generated -->

and this script rewrites what is between them from the tables `dynrl plot` and
`dynrl findings` wrote (docs/figures/<room>/summary.csv, paired.csv,
classification.csv, findings.csv, findings_windows.csv; docs/figures/fidelity/
findings.csv). A table whose CSV is missing is left as it is, with a note. `--check`
changes nothing and exits 1 if a page is not what the CSVs give (for a test or CI).

    .venv/bin/python docs/scripts/results_tables.py            # rewrite the pages
    .venv/bin/python docs/scripts/results_tables.py --check    # are they up to date?
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
FIG = DOCS / "figures"
MARK = re.compile(r"(<!-- generated: (?P<name>[\w./-]+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)


def read(path: Path) -> list[dict[str, str]] | None:
    if not path.is_file():
        return None
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def num(v: str | float | None, digits: int | None = None) -> str:
    """A number as the pages print it: 'never' for inf, '-' for empty/NaN, thousands
    separated from 1000 on, else 3 significant digits (or ``digits`` decimals)."""
    if v is None or v == "":
        return "–"
    x = float(v)
    if math.isnan(x):
        return "–"
    if math.isinf(x):
        return "never" if x > 0 else "−never"
    if digits is not None:
        s = f"{x:.{digits}f}"
    elif abs(x) >= 1000:
        s = f"{x:,.0f}"
    elif abs(x) >= 100:
        s = f"{x:.0f}"
    elif abs(x) >= 10:
        s = f"{x:.1f}"
    else:
        s = f"{x:.2f}"
    return s.replace("-", "−")


def pval(v: str | None) -> str:
    return "–" if v in (None, "") or math.isnan(float(v)) else f"{float(v):.2g}"


def signed(v: str | float, digits: int | None = None) -> str:
    s = num(v, digits)
    return s if s.startswith(("−", "–", "never")) else "+" + s


def iv(r: dict[str, str], k: str, digits: int | None = None) -> str:
    """``estimate [lo, hi]`` of a summary column ('–' where the CSV lacks it)."""
    if r.get(k) in (None, ""):
        return "–"
    return f"{num(r[k], digits)} [{num(r.get(k + '_lo'), digits)}, {num(r.get(k + '_hi'), digits)}]"


def table(head: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _paper_groups(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    keep = [r for r in rows if r["detector"] in ("none", "macd")]
    return sorted(keep, key=lambda r: (r["method"] != "QL", r["change_kind"] == "none",
                                       r["change_kind"] == "abrupt", int(r["change_start"])))


def summary(folder: Path) -> str | None:
    rows = read(folder / "summary.csv")
    if rows is None:
        return None
    body = []
    for r in _paper_groups(rows):
        who = r["method"]
        if r["change_kind"] == "none":
            body.append([f"{who}, no change", "–", "–", "–", "–", "–", "–", iv(r, "final_level"), "–"])
            continue
        if r["change_kind"] in ("abrupt", "goal") and r["change_start"] == "0":
            body.append([f"{who}, changed room from episode 0", "–", "–", "–", "–", "–", "–",
                         iv(r, "final_level"), "–"])
            continue
        body.append([who, r["change_start"], iv(r, "steps_before"), iv(r, "peak"), iv(r, "recovery"),
                     iv(r, "area_window"), iv(r, "area_window_vs_closed"), iv(r, "final_level"),
                     num(r.get("false_detections")) if r["method"] != "QL" else "–"])
    lev = next((r for r in rows if r.get("recovery_basis")), None)
    head = ["method", "t_ES", "steps, 100 ep. before", "peak after", "recovery (episodes)",
            f"area, {lev.get('area_window_episodes') or 1000 if lev else 1000} ep. from the closure",
            "the same vs the changed room from 0", "final level", "false detections / run"]
    note = (f"\nRecovery level: {num(lev['recovery_reference'])} steps ({lev['recovery_basis']}).\n"
            if lev else "")
    return table(head, body) + note


def areas(folder: Path) -> str | None:
    rows = read(folder / "summary.csv")
    if rows is None:
        return None
    body = [[r["method"], r["change_start"], iv(r, "area"), iv(r, "area_vs_control"), iv(r, "area_window"),
             iv(r, "area_window_vs_closed")]
            for r in _paper_groups(rows) if r["change_kind"] not in ("none",) and r["change_start"] != "0"]
    return table(["method", "t_ES", "area to the end", "area vs no-change run", "area, fixed window from the closure",
                  "fixed window vs changed room from 0"], body)


def paired(folder: Path) -> str | None:
    rows = read(folder / "paired.csv")
    if rows is None:
        return None
    metrics = ("area", "area_window", "area_window_vs_closed", "recovery", "final_level")
    sel = [r for r in rows if r["detector"] == "macd" and r["metric"] in metrics]
    starts = sorted({int(r["change_start"]) for r in sel})
    body = []
    for s in starts:
        cells = [str(s)]
        for m in metrics:
            r = next((x for x in sel if int(x["change_start"]) == s and x["metric"] == m), None)
            cells.append("–" if r is None else f"{signed(r['diff'])} [{signed(r['diff_lo'])}, {signed(r['diff_hi'])}], "
                         f"p {pval(r['p'])}, Holm {pval(r['p_holm'])}")
        body.append(cells)
    m = sel[0]["comparisons"] if sel else "0"
    return (table(["t_ES", "area", "area, fixed window", "fixed window vs changed room", "recovery", "final level"],
                  body) + f"\n({m} comparisons in `paired.csv`, Holm over all of them.)\n")


def detection(folder: Path) -> str | None:
    rows = read(folder / "summary.csv")
    if rows is None:
        return None
    body = [[r["change_start"], iv(r, "precision"), iv(r, "precision_null"), iv(r, "precision_vs_null"),
             iv(r, "recall"), iv(r, "recall_vs_null"), num(r.get("visited_states")), r.get("null_basis", "")]
            for r in _paper_groups(rows) if r["method"] == "PD" and r["change_kind"] != "none"
            and r["change_start"] != "0"]
    return table(["t_ES", "precision", "its null", "precision − null", "recall", "recall − null",
                  "states visited in the window", "visits from"], body)


def findings(folder: Path) -> str | None:
    rows = read(folder / "findings.csv")
    if rows is None:
        return None
    r = rows[0]
    names = [k for k in r if re.match(r"F\d ", k)]
    body = [[k, f"**{r[k].split(':', 1)[0]}**", r[k].split(":", 1)[1].strip() if ":" in r[k] else ""] for k in names]
    return (table(["finding", "verdict", "the numbers"], body)
            + f"\n({r.get('comparisons', '?')} comparisons, {r.get('criterion', '')}; influence window "
              f"{r.get('window') or '1000'} "
              "episodes.)\n")


def windows(folder: Path) -> str | None:
    rows = read(folder / "findings_windows.csv")
    if rows is None:
        return None
    comps = list(dict.fromkeys(x["comparison"] for x in rows if x["finding"] == "F1"))
    ws = list(dict.fromkeys(x["window"] for x in rows))
    body = []
    for c in comps:
        cells = [c]
        for w in ws:
            x = next((y for y in rows if y["comparison"] == c and y["window"] == w), None)
            cells.append("–" if x is None else f"{signed(x['diff'], 1)} [{signed(x['lo'], 1)}, {signed(x['hi'], 1)}], "
                         f"p {pval(x['p'])}, Holm {pval(x['p_holm'])}")
        body.append(cells)
    verdicts = ["F1 verdict"] + [next(y["verdict"] for y in rows if y["window"] == w and y["finding"] == "F1")
                                 for w in ws]
    body.append([f"**{v}**" for v in verdicts])
    return table(["comparison (steps per episode)"] + [f"{w} episodes" if w != "end" else "to the end" for w in ws],
                 body)


def classification(folder: Path) -> str | None:
    rows = read(folder / "classification.csv")
    if rows is None:
        return None
    body = [[r["method"], "no change" if r["change_kind"] == "none" else
             ("changed room from 0" if r["change_start"] == "0" else r["change_start"]),
             r["type"], r.get("entropy_basis", ""), num(r.get("impulse_share")), num(r.get("rise_calibrated"), 3),
             num(r.get("control_false_positive")), num(r.get("control_false_positive_heldout"))]
            for r in sorted(rows, key=lambda r: (r["method"], r["change_kind"] == "none", int(r["change_start"])))]
    return table(["method", "t_ES", "type", "entropy", "impulse share", "calibrated rise",
                  "no-change false positives, uncalibrated", "held out, calibrated"], body)


def matrix(path: Path) -> str | None:
    rows = read(path)
    if rows is None:
        return None
    names = [k for k in rows[0] if re.match(r"F\d ", k)]
    body = [[r["variant"], *(r[k] for k in names), r["holds"]] for r in rows]
    return table(["variant", *names, "holds"], body) + (
        f"\n({rows[0]['comparisons_total']} comparisons, {rows[0]['criterion']}.)\n")


#: name -> what makes it
TABLES: dict[str, Callable[[], str | None]] = {}
for room in ("paper", "gradual"):
    d = FIG / room
    for name, fn in (("summary", summary), ("areas", areas), ("paired", paired), ("detection", detection),
                     ("findings", findings), ("windows", windows), ("classification", classification)):
        TABLES[f"{room}/{name}"] = (lambda fn=fn, d=d: fn(d))
TABLES["fidelity/matrix"] = lambda: matrix(FIG / "fidelity" / "findings.csv")
TABLES["confirm/findings"] = lambda: findings(FIG / "confirm")


def render(text: str, notes: list[str]) -> str:
    def sub(m: re.Match[str]) -> str:
        name = m.group("name")
        make = TABLES.get(name)
        got = make() if make else None
        if got is None:
            notes.append(f"{name}: {'no such table' if make is None else 'its CSV is missing'}; left as it is")
            return m.group(0)
        return m.group(1) + got + m.group(4)

    return MARK.sub(sub, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is out of date")
    a = ap.parse_args(argv)
    stale = []
    for page in (DOCS / "results.md", DOCS / "fidelity.md"):
        notes: list[str] = []
        old = page.read_text()
        new = render(old, notes)
        for n in notes:
            print(f"note: {page.name}: {n}", file=sys.stderr)
        if new != old:
            stale.append(page.name)
            if not a.check:
                page.write_text(new)
    if a.check and stale:
        print("out of date: " + ", ".join(stale), file=sys.stderr)
        return 1
    print(("rewrote: " + ", ".join(stale)) if stale and not a.check else "up to date")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

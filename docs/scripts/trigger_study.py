"""The trigger study (configs/react/triggers/): the compute frontier and its paired tests.

For every row of the frontier sweep and every cell (the wall extends or the goal moves,
at t_ES = 500 or 1500):

- the post-change excess: the mean steps per episode over the optimum in effect
  (the room's shortest path after the change / 25 mm) in the 1000 episodes from t_ES,
  as a ratio to QL's, paired by seed, with a 95% paired bootstrap interval;
- the compute: the planning updates (the ``plan_updates`` column) per 1000 episodes of a
  run, and the share of episodes with any planning (the duty cycle) over the whole run;
- the pre-change level: the mean steps of the 500 episodes before t_ES, as a ratio to QL's
  (one-sided criterion: no more than 1.10);
- from the no-change twin (static sweep): the share of episodes 1000-5000 with planning.

The paired tests, for every detector row (ph_*, adwin_*, macd_*, model_*) and cell: its
excess against its rate-matched random trigger (``MATCH``) and against every Dyna-Q row
whose planning updates are no more than its own, one-sided paired t-tests (less excess),
Holm-adjusted over all the row's tests (its cells and comparators together: stricter than
over the cells alone). A row *wins* a cell when every one of its tests there has an
adjusted p < 0.05; it meets the issue's goal with wins in at least 3 of the 4 cells, a
pre-change level at most 1.10 of QL's in every cell, and planning in at most 10 % of the
static room's episodes 1000-5000.

Writes docs/figures/react/frontier.csv, frontier_tests.csv and frontier.png; prints the
tables in Markdown. ``--rates`` prints, for each detector row, the random trigger rate
whose window (of the same length) would plan in the same share of episodes.

    python docs/scripts/trigger_study.py [--frontier DIR ...] [--static DIR ...] [--rates]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import dynrl_cli  # noqa: E402
from dynrl_cli.analysis.reference import change_reference  # noqa: E402
from dynrl_cli.analysis.stats import holm, paired_t  # noqa: E402
from dynrl_cli.world.layout import load_layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "figures" / "react"
LAYOUT = ROOT / "configs" / "layouts" / "paper.yaml"
WINDOW, PRE, N_BOOT, STATIC_FROM = 1000, 500, 10_000, 1000
COLUMNS = ["variant", "change_kind", "change_start", "seed", "episode", "steps", "plan_updates"]
DETECTORS = ("ph_", "adwin_", "macd_", "model_")
#: The random trigger matched to each detector's duty cycle (its row in the sweep).
MATCH = {"ph": "random_ph", "adwin": "random_adwin", "macd": "random_macd", "model": "random_model"}


def family(row: str) -> str:
    if row == "ql":
        return "ql"
    if row.startswith("dynaq"):
        return "dynaq"
    if row.startswith(("oracle", "tes_")):
        return "oracle"
    if row.startswith(("random", "periodic")):
        return "trigger"
    return "detector"


def load(folders: list[Path]) -> dict[tuple[str, str, int], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(variant, kind, start) -> (seeds, steps (R, E), plan_updates (R, E)), from the runs
    of one or more folders (the same sweep run for different seeds, say)."""
    df = dynrl_cli.load_results(folders, columns=COLUMNS)
    out = {}
    for (v, k, s), g in df.groupby(["variant", "change_kind", "change_start"], sort=True):
        st = g.pivot(index="seed", columns="episode", values="steps")
        pu = g.pivot(index="seed", columns="episode", values="plan_updates")
        out[(str(v), str(k), int(s))] = (st.index.to_numpy(), st.to_numpy(float), pu.to_numpy(float))
    return out


def one_sided(diffs: np.ndarray) -> tuple[float, float, float, float]:
    """Mean paired difference, its 95% t interval, and the one-sided p of 'less than 0'."""
    r = paired_t(diffs)
    p = r.p / 2 if r.diff < 0 else 1 - r.p / 2
    if not math.isfinite(r.p):
        p = math.nan
    return r.diff, r.lo, r.hi, p


def frontier(runs: dict, static: dict | None) -> list[dict[str, Any]]:
    rng = np.random.default_rng(0)
    lay = load_layout(LAYOUT)
    rows = []
    cells = sorted({(k, s) for _, k, s in runs if k != "none"})
    for kind, start in cells:
        E = runs[("ql", kind, start)][1].shape[1]
        after = change_reference(lay, kind, start, 175, 500, 25.0, 25.0, E).after
        q_seeds, q_steps, _ = runs[("ql", kind, start)]
        for (v, k, s), (seeds, steps, plan) in runs.items():
            if (k, s) != (kind, start):
                continue
            common = np.intersect1d(seeds, q_seeds)
            a = steps[np.searchsorted(seeds, common)]
            b = q_steps[np.searchsorted(q_seeds, common)]
            pl = plan[np.searchsorted(seeds, common)]
            ex = (a[:, start:start + WINDOW] - after).mean(axis=1)
            q_ex = (b[:, start:start + WINDOW] - after).mean(axis=1)
            lo_pre = max(0, start - PRE)
            pre = a[:, lo_pre:start].mean(axis=1)
            q_pre = b[:, lo_pre:start].mean(axis=1)
            idx = rng.integers(0, len(ex), size=(N_BOOT, len(ex)))
            boot = ex[idx].mean(axis=1) / q_ex[idx].mean(axis=1)
            lo, hi = np.percentile(boot, [2.5, 97.5])
            duty_static = math.nan
            if static is not None and (v, "none", s) in static:
                sp = static[(v, "none", s)][2]
                duty_static = float((sp[:, STATIC_FROM:] > 0).mean())
            elif static is not None:
                cand = [key for key in static if key[0] == v]
                if cand:
                    sp = static[cand[0]][2]
                    duty_static = float((sp[:, STATIC_FROM:] > 0).mean())
            rows.append({
                "row": v, "family": family(v), "change_kind": kind, "change_start": start,
                "seeds": len(common), "excess": float(ex.mean()), "ql_excess": float(q_ex.mean()),
                "ratio": float(ex.mean() / q_ex.mean()), "ratio_lo": float(lo), "ratio_hi": float(hi),
                "updates_per_1000": float(pl.sum(axis=1).mean() / E * 1000),
                "duty": float((pl > 0).mean()),
                "pre_ratio": float(pre.mean() / q_pre.mean()),
                "static_duty": duty_static,
                "_ex": ex, "_seeds": common})
    return rows


def tests(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by = {(r["row"], r["change_kind"], r["change_start"]): r for r in rows}
    out = []
    for r in rows:
        if not r["row"].startswith(DETECTORS):
            continue
        cell = (r["change_kind"], r["change_start"])
        comps = []
        m = MATCH.get(r["row"].split("_")[0])
        if m and (m, *cell) in by:
            comps.append(by[(m, *cell)])
        comps += [by[(d, *cell)] for d in sorted({x["row"] for x in rows if x["family"] == "dynaq"})
                  if (d, *cell) in by and by[(d, *cell)]["updates_per_1000"] <= r["updates_per_1000"]]
        for c in comps:
            seeds = np.intersect1d(r["_seeds"], c["_seeds"])
            d = (r["_ex"][np.searchsorted(r["_seeds"], seeds)]
                 - c["_ex"][np.searchsorted(c["_seeds"], seeds)])
            est, lo, hi, p = one_sided(d)
            out.append({"row": r["row"], "change_kind": cell[0], "change_start": cell[1],
                        "against": c["row"], "against_updates_per_1000": c["updates_per_1000"],
                        "diff": est, "diff_lo": lo, "diff_hi": hi, "p": p, "n": len(seeds)})
    for name in {t["row"] for t in out}:
        mine = [t for t in out if t["row"] == name]
        for t, a in zip(mine, holm([t["p"] for t in mine]), strict=True):
            t["p_holm"] = float(a)
    return out


def verdicts(rows: list[dict[str, Any]], tst: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for name in sorted({t["row"] for t in tst}):
        mine = [r for r in rows if r["row"] == name]
        won = []
        for r in mine:
            cell = (r["change_kind"], r["change_start"])
            ts = [t for t in tst if t["row"] == name and (t["change_kind"], t["change_start"]) == cell]
            has_random = any(t["against"].startswith("random") for t in ts)
            if ts and has_random and all(t["p_holm"] < 0.05 and t["diff"] < 0 for t in ts):
                won.append(f"{cell[0]}@{cell[1]}")
        pre = max(r["pre_ratio"] for r in mine)
        sd = [r["static_duty"] for r in mine if not math.isnan(r["static_duty"])]
        duty = max(sd) if sd else math.nan
        out.append({"row": name, "cells_won": len(won), "won": " ".join(won), "worst_pre_ratio": pre,
                    "static_duty": duty,
                    "goal": bool(len(won) >= 3 and pre <= 1.10 and duty <= 0.10)})
    return out


def suggest_rates(rows: list[dict[str, Any]], window: int = 100) -> None:
    print("\nrandom trigger rates matched to each detector row's duty cycle (the share of "
          f"episodes it plans in, mean over the cells; a window of {window} episodes after the "
          "trigger's own):")
    for name in sorted({r["row"] for r in rows if r["row"].startswith(DETECTORS)}):
        d = float(np.mean([r["duty"] for r in rows if r["row"] == name]))
        rate = 1 - (1 - min(d, 0.999)) ** (1 / (window + 1))
        print(f"  {name}: duty {d:.3f} -> detector.rate {rate:.4f}")


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    keys = [k for k in rows[0] if not k.startswith("_")]
    with path.open("w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys) + "\n")


def print_tables(rows: list[dict[str, Any]], tst: list[dict[str, Any]], ver: list[dict[str, Any]]) -> None:
    for kind, start in sorted({(r["change_kind"], r["change_start"]) for r in rows}):
        rs = sorted((r for r in rows if (r["change_kind"], r["change_start"]) == (kind, start)),
                    key=lambda r: r["updates_per_1000"])
        print(f"\n#### `{kind}` at t_ES = {start} (QL's excess "
              f"{rs[0]['ql_excess']:.1f} steps per episode)\n")
        print("| row | seeds | updates / 1000 ep. | duty | excess ratio to QL [95%] | pre-change / QL's | "
              "static duty (ep. 1000+) |")
        print("|---|---|---|---|---|---|---|")
        for r in rs:
            sd = "" if math.isnan(r["static_duty"]) else f"{r['static_duty']:.2f}"
            print(f"| {r['row']} | {r['seeds']} | {r['updates_per_1000'] / 1e6:.2f} M | {r['duty']:.2f} | "
                  f"{r['ratio']:.3f} "
                  f"[{r['ratio_lo']:.3f}, {r['ratio_hi']:.3f}] | {r['pre_ratio']:.2f} | {sd} |")
    print("\n#### Paired tests (excess of the row minus the comparator, steps per episode; one-sided, "
          "Holm over each row's tests)\n")
    print("| row | cell | against | its updates / 1000 ep. | diff [95%] | p | p (Holm) |")
    print("|---|---|---|---|---|---|---|")
    for t in tst:
        print(f"| {t['row']} | {t['change_kind']}@{t['change_start']} | {t['against']} | "
              f"{t['against_updates_per_1000'] / 1e6:.2f} M | {t['diff']:+.1f} [{t['diff_lo']:+.1f}, "
              f"{t['diff_hi']:+.1f}] | {t['p']:.3g} | {t['p_holm']:.3g} |")
    print("\n#### Verdicts (goal: wins in >= 3 cells, pre-change <= 1.10 of QL's, static duty <= 0.10)\n")
    print("| row | cells won | which | worst pre-change ratio | static duty | goal |")
    print("|---|---|---|---|---|---|")
    for v in ver:
        print(f"| {v['row']} | {v['cells_won']} | {v['won']} | {v['worst_pre_ratio']:.2f} | "
              f"{v['static_duty']:.2f} | {'yes' if v['goal'] else 'no'} |")


COLORS = {"ql": "black", "dynaq": "tab:orange", "oracle": "tab:purple", "trigger": "tab:grey",
          "detector": "tab:blue"}


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    cells = sorted({(r["change_kind"], r["change_start"]) for r in rows})
    ncol = min(2, len(cells))
    nrow = (len(cells) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.4 * ncol, 4.6 * nrow), squeeze=False)
    for ax, (kind, start) in zip(axes.flat, cells, strict=False):
        rs = [r for r in rows if (r["change_kind"], r["change_start"]) == (kind, start)]
        for r in rs:
            c = COLORS[r["family"]]
            if r["row"].startswith("model_"):
                c = "tab:green"
            ax.errorbar([r["updates_per_1000"]], [r["ratio"]],
                        yerr=[[r["ratio"] - r["ratio_lo"]], [r["ratio_hi"] - r["ratio"]]],
                        fmt="o", color=c, ms=4, capsize=2)
            ax.annotate(r["row"], (r["updates_per_1000"], r["ratio"]), fontsize=6,
                        xytext=(3, 2), textcoords="offset points")
        dq = sorted((r for r in rs if r["family"] == "dynaq"), key=lambda r: r["updates_per_1000"])
        ax.plot([r["updates_per_1000"] for r in dq], [r["ratio"] for r in dq], color="tab:orange", lw=0.8)
        ax.set_xscale("symlog", linthresh=1e4)
        ax.set_xlabel("planning updates per 1000 episodes")
        ax.set_ylabel("post-change excess / QL's (paired)")
        ax.set_title(f"{kind} at t_ES = {start}", fontsize=9)
        ax.axhline(1.0, color="grey", lw=0.6)
    for ax in list(axes.flat)[len(cells):]:
        ax.set_visible(False)
    from matplotlib.lines import Line2D

    legend = [Line2D([], [], marker="o", ls="none", color=c, label=t) for c, t in (
        ("black", "QL"), ("tab:orange", "Dyna-Q, k = 2 ... 20"), ("tab:purple", "oracle / planning from t_ES"),
        ("tab:grey", "random and periodic triggers"), ("tab:blue", "entropy detectors (PH, ADWIN, MACD)"),
        ("tab:green", "the model detector"))]
    fig.legend(handles=legend, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frontier", type=Path, nargs="+", default=[ROOT / "results" / "triggers-frontier"])
    ap.add_argument("--static", type=Path, nargs="+", default=[ROOT / "results" / "triggers-static"])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--rates", action="store_true", help="print the duty-matched random rates")
    args = ap.parse_args()
    runs = load(args.frontier)
    static = load(args.static) if all((d / "runs").is_dir() for d in args.static) else None
    rows = frontier(runs, static)
    tst = tests(rows)
    ver = verdicts(rows, tst)
    print_tables(rows, tst, ver)
    if args.rates:
        suggest_rates(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "frontier.csv")
    if tst:
        write_csv(tst, args.out / "frontier_tests.csv")
    figure(rows, args.out / "frontier.png")


if __name__ == "__main__":
    main()

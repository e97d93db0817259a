"""The whole reactions study (every sweep of configs/react/): one ranking table and figures.

For every row of every sweep (a reaction and its detector, an oracle, a baseline, a
reading), each kind of change and each change start: the mean excess steps per episode
over the after-change optimum (the room's shortest path after the change / 25 mm) in the
1000 episodes from t_ES, as a ratio to its QL reference's, paired by seed, with a 95%
bootstrap interval over seeds (both rows' seeds resampled together); and the pre-change
level (mean steps of the 500 episodes before t_ES) as a ratio to QL's.

The QL reference of a row: the `ql` row of the same folder (core, baselines, gradual),
the `ql` row of react-baselines (reactions and oracle, which have no QL of their own:
the same room, schedule and seeds), or the reading's own QL (readings: the same variant,
method QL). A folder not run yet is left out with a note.

Writes docs/figures/react/study.csv, ranking.png (the paper room), others.png (the
gradual room and the readings) and prints Markdown tables.

    .venv/bin/python docs/scripts/react_study.py [RESULTS_DIR]
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import dynrl_cli  # noqa: E402
from dynrl_cli.analysis.reference import change_reference  # noqa: E402
from dynrl_cli.world.layout import load_layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results"
OUT = ROOT / "docs" / "figures" / "react"
LAYOUTS = ROOT / "configs" / "layouts"
WINDOW, PRE, N_BOOT = 1000, 500, 10_000
COLUMNS = ["variant", "method", "detector", "change_kind", "change_start", "seed", "episode", "steps"]


@dataclass(frozen=True)
class Source:
    folder: str
    label: str
    reference: str | None  # the folder of the QL reference when not this one


SOURCES = [
    Source("react-core", "core", None),
    Source("react-reactions", "reactions", "react-baselines"),
    Source("react-oracle", "oracle", "react-baselines"),
    Source("react-baselines", "baselines", None),
    Source("react-gradual", "gradual", None),
    Source("react-readings", "readings", None),
]


def _layout(src: Source, variant: str) -> str:
    if src.label == "gradual":
        return "gradual.yaml"
    if src.label == "readings" and variant == "walls":
        return "internal_walls.yaml"
    return "paper.yaml"


def _row(src: Source, g: pd.DataFrame) -> str:
    v = str(g.variant.iloc[0])
    if src.label == "reactions":
        return f"{'ph' if g.detector.iloc[0] == 'page_hinkley' else g.detector.iloc[0]}_{v}"
    if src.label == "oracle":
        return f"oracle_{v}"
    if src.label == "readings":
        return f"{v}_{str(g.method.iloc[0]).lower()}"
    return v


def _matrix(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, steps of shape seeds x episodes)."""
    v = g.pivot(index="seed", columns="episode", values="steps")
    return v.index.to_numpy(), v.to_numpy(dtype=float)


def _load(name: str) -> pd.DataFrame | None:
    d = RESULTS / name
    if not (d / "runs").is_dir():
        return None
    df = dynrl_cli.load_results(d, columns=COLUMNS)
    return df


def study() -> list[dict[str, Any]]:
    rng = np.random.default_rng(0)
    frames = {s.folder: _load(s.folder) for s in SOURCES}
    rows: list[dict[str, Any]] = []
    optimum: dict[tuple[str, str, int], float] = {}
    for src in SOURCES:
        df = frames[src.folder]
        if df is None:
            print(f"note: {RESULTS / src.folder} not run: left out", file=sys.stderr)
            continue
        ref_df = frames[src.reference] if src.reference else df
        if ref_df is None:
            print(f"note: {src.folder} needs {src.reference} for its QL: left out", file=sys.stderr)
            continue
        keys = ["variant", "method", "detector", "change_kind", "change_start"]
        for _, g in df.groupby(keys, sort=True):
            kind, start, variant = str(g.change_kind.iloc[0]), int(g.change_start.iloc[0]), str(g.variant.iloc[0])
            lay_name = _layout(src, variant)
            if (lay_name, kind, start) not in optimum:
                lay = load_layout(LAYOUTS / lay_name)
                optimum[(lay_name, kind, start)] = change_reference(lay, kind, start, 175, 500, 25.0, 25.0,
                                                                    2500).after
            after = optimum[(lay_name, kind, start)]
            if src.label == "readings":
                q = ref_df[(ref_df.variant == variant) & (ref_df.method == "QL")]
            else:
                q = ref_df[ref_df.variant == "ql"]
            q = q[(q.change_kind == kind) & (q.change_start == start)]
            seeds, steps = _matrix(g)
            q_seeds, q_steps = _matrix(q)
            common = np.intersect1d(seeds, q_seeds)
            a = steps[np.searchsorted(seeds, common)]
            b = q_steps[np.searchsorted(q_seeds, common)]
            ex = (a[:, start:start + WINDOW] - after).mean(axis=1)
            q_ex = (b[:, start:start + WINDOW] - after).mean(axis=1)
            pre = a[:, start - PRE:start].mean(axis=1)
            q_pre = b[:, start - PRE:start].mean(axis=1)
            idx = rng.integers(0, len(ex), size=(N_BOOT, len(ex)))
            boot = ex[idx].mean(axis=1) / q_ex[idx].mean(axis=1)
            lo, hi = np.percentile(boot, [2.5, 97.5])
            method = str(g.method.iloc[0])
            detector = str(g.detector.iloc[0]) if method == "PD" else ""
            ratio, pre_ratio = ex.mean() / q_ex.mean(), pre.mean() / q_pre.mean()
            rows.append({"sweep": src.label, "row": _row(src, g), "method": method, "detector": detector,
                         "room": lay_name.removesuffix(".yaml"), "change_kind": kind, "change_start": start,
                         "seeds": len(common), "excess": ex.mean(), "ql_excess": q_ex.mean(), "ratio": ratio,
                         "ratio_lo": lo, "ratio_hi": hi, "pre_ratio": pre_ratio,
                         "goal": bool(ratio <= 0.5 and abs(pre_ratio - 1) <= 0.1 and detector not in ("", "oracle"))})
    return rows


def write(rows: list[dict[str, Any]]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with (OUT / "study.csv").open("w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(f"{r[k]:.4f}" if isinstance(r[k], float) else str(r[k]) for k in keys) + "\n")


def table(rows: list[dict[str, Any]]) -> None:
    for (room, kind, start), rs in sorted(_panels(rows).items()):
        print(f"\n#### {room} room, change `{kind}` at t_ES = {start}\n")
        print("| # | row | sweep | excess steps / ep. | ratio to QL [95%] | pre-change / QL's |")
        print("|---|---|---|---|---|---|")
        for i, r in enumerate(rs, 1):
            mark = " **(goal)**" if r["goal"] else ""
            print(f"| {i} | {r['row']}{mark} | {r['sweep']} | {r['excess']:.1f} | {r['ratio']:.2f} "
                  f"[{r['ratio_lo']:.2f}, {r['ratio_hi']:.2f}] | {r['pre_ratio']:.2f} |")


def glance(rows: list[dict[str, Any]]) -> None:
    """One line per row of the paper room: its ratio in each of the four changes, ranked
    by the mean ratio; a dagger where the pre-change level is not within 10% of QL's."""
    panels = {k: v for k, v in _panels(rows).items() if k[0] == "paper"}
    keys = sorted(panels, key=lambda k: (k[1], k[2]))
    table: dict[str, dict[tuple[str, str, int], dict[str, Any]]] = {}
    for k in keys:
        for r in panels[k]:
            table.setdefault(r["row"], {})[k] = r
    order = sorted(table, key=lambda n: float(np.mean([r["ratio"] for r in table[n].values()])))
    print("\n| rank | row | " + " | ".join(f"{k[1]} at {k[2]}" for k in keys) + " | mean |")
    print("|---|---|" + "---|" * (len(keys) + 1))
    for i, n in enumerate(order, 1):
        cells = []
        for k in keys:
            r = table[n].get(k)
            if r is None:
                cells.append("")
                continue
            mark = "" if abs(r["pre_ratio"] - 1) <= 0.1 else " †"
            cells.append(f"**{r['ratio']:.2f}**{mark}" if r["goal"] else f"{r['ratio']:.2f}{mark}")
        mean = float(np.mean([r["ratio"] for r in table[n].values()]))
        print(f"| {i} | {n} | " + " | ".join(cells) + f" | {mean:.2f} |")


def _panels(rows: list[dict[str, Any]]) -> dict[tuple[str, str, int], list[dict[str, Any]]]:
    out: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    seen: set[tuple[str, str, int, str]] = set()
    for r in rows:
        if r["row"] == "ql" and r["sweep"] not in ("baselines", "gradual"):
            continue  # one QL row per panel (the reference, ratio 1)
        if r["sweep"] == "readings" and r["method"] == "QL":
            continue  # each reading's own reference
        room = "paper" if r["sweep"] != "readings" else "readings"
        if r["sweep"] == "gradual":
            room = "gradual"
        k = (room, r["change_kind"], r["change_start"], r["row"])
        if k in seen:  # a row in two sweeps (core and reactions): keep the first
            continue
        seen.add(k)
        out.setdefault(k[:3], []).append(r)
    return {k: sorted(v, key=lambda r: r["ratio"]) for k, v in out.items()}


def figure(rows: list[dict[str, Any]], rooms: tuple[str, ...], name: str) -> None:
    """One panel per (room, change kind, start): each row's ratio to QL with its interval,
    and its pre-change level as a ratio to QL's (a grey bar; 1 = QL's). The rows are in
    one fixed order in every panel (by their mean ratio over the figure's panels), so a
    row sits at the same height everywhere; a row missing from a panel leaves a gap."""
    panels = {k: v for k, v in _panels(rows).items() if k[0] in rooms}
    if not panels:
        return
    keys = sorted(panels)
    ratios: dict[str, list[float]] = {}
    for v in panels.values():
        for r in v:
            ratios.setdefault(f"{r['row']} ({r['sweep']})", []).append(float(r["ratio"]))
    order = sorted(ratios, key=lambda n: (float(np.mean(ratios[n])), n))  # best (lowest) first
    pos = {n: len(order) - 1 - i for i, n in enumerate(order)}  # best at the top
    ncol = min(2, len(keys))
    nrow = (len(keys) + ncol - 1) // ncol
    height = len(order) * 0.28 + 1.2
    legend_in = 0.8 if ncol > 1 else 1.3  # the legend below: 3 lines in 2 columns, or 5 in one
    fig_h = height * nrow + legend_in
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, fig_h), squeeze=False)
    for ax, k in zip(axes.flat, keys, strict=False):
        for r in panels[k]:
            yi = pos[f"{r['row']} ({r['sweep']})"]
            c = ("tab:green" if r["goal"] else ("tab:purple" if r["detector"] == "oracle" else
                                                ("tab:orange" if r["method"] != "PD" else "tab:blue")))
            ax.errorbar([r["ratio"]], [yi], xerr=[[r["ratio"] - r["ratio_lo"]], [r["ratio_hi"] - r["ratio"]]],
                        fmt="o", color=c, capsize=2, ms=4, zorder=3)
            ax.plot([r["pre_ratio"]], [yi], marker="|", color="0.35", ms=9, mew=1.6, ls="none", zorder=2)
        ax.axvline(1.0, color="grey", lw=0.8)
        ax.axvline(0.5, color="tab:green", lw=0.8, ls="--")
        ax.set_ylim(-0.7, len(order) - 0.3)
        ax.set_yticks(range(len(order)), [n for n in sorted(pos, key=pos.__getitem__)], fontsize=7)
        ax.grid(True, axis="y", color="0.93", lw=0.6)
        ax.set_xlabel("excess steps over the optimum / QL's, paired by seed")
        room = {r["room"] for r in panels[k]}
        where = f"{k[0]} room" if k[0] != "readings" else "readings (rooms: " + ", ".join(sorted(room)) + ")"
        ax.set_title(f"{where}, {k[1]} at t_ES = {k[2]}", fontsize=9)
    for ax in list(axes.flat)[len(keys):]:
        ax.set_visible(False)
    from matplotlib.lines import Line2D

    legend = [Line2D([], [], marker="o", ls="none", color=c, label=t) for c, t in (
        ("tab:green", "a real detector meeting the goal (ratio <= 0.5, pre-change within 10%)"),
        ("tab:blue", "a real detector (MACD or Page-Hinkley)"), ("tab:purple", "the oracle at the closure"),
        ("tab:orange", "a baseline without a detector (QL, Dyna-Q, Dyna-Q+)"))]
    legend.append(Line2D([], [], marker="|", ls="none", color="0.35", ms=9, mew=1.6,
                         label="pre-change level / QL's (the same scale: 1 = QL's)"))
    fig.legend(handles=legend, loc="lower center", ncol=2 if ncol > 1 else 1, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, legend_in / fig_h, 1, 1))
    fig.savefig(OUT / name, dpi=110)
    plt.close(fig)


def main() -> None:
    rows = study()
    if not rows:
        raise SystemExit("no react folder under " + str(RESULTS))
    write(rows)
    glance(rows)
    table(rows)
    figure(rows, ("paper",), "ranking.png")
    figure(rows, ("gradual", "readings"), "others.png")


if __name__ == "__main__":
    main()

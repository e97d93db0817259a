"""The reactions study's headline numbers, from a results folder of configs/react/core.yaml.

For every row (variant) and change start: the mean excess steps per episode over the
after-change optimum (shortest path after the change / 25 mm) in the 1000 episodes from
t_ES, as a ratio to QL's, paired by seed (the same seeds, room and schedule), with a 95%
bootstrap interval over seeds (the seeds resampled together for both rows); and the
pre-change level (mean steps of the 500 episodes before t_ES) as a ratio to QL's.
Writes docs/figures/react/goal.csv and goal.png and prints a Markdown table.

    .venv/bin/python docs/scripts/react_goal.py [results/react-core]
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import dynrl_cli  # noqa: E402
from dynrl_cli.analysis.reference import change_reference  # noqa: E402
from dynrl_cli.world.layout import load_layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SRC = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "react-core"
OUT = ROOT / "docs" / "figures" / "react"
WINDOW, PRE, N_BOOT = 1000, 500, 10_000


def main() -> None:
    df = dynrl_cli.load_results(SRC)
    lay = load_layout(ROOT / "configs" / "layouts" / "paper.yaml")
    rng = np.random.default_rng(0)
    rows = []
    for start in sorted(df.change_start.unique()):
        ref = change_reference(lay, "extend", int(start), 175, 500, 25.0, 25.0, 2500)
        sub = df[df.change_start == start]

        def per_seed(variant: str, sub: pd.DataFrame = sub, start: int = int(start),
                     after: float = ref.after) -> tuple[np.ndarray, np.ndarray]:
            v = sub[sub.variant == variant].pivot(index="seed", columns="episode", values="steps")
            steps = v.to_numpy(dtype=float)
            excess = (steps[:, start:start + WINDOW] - after).mean(axis=1)
            pre = steps[:, start - PRE:start].mean(axis=1)
            return excess, pre

        q_ex, q_pre = per_seed("ql")
        for variant in sorted(sub.variant.unique()):
            ex, pre = per_seed(variant)
            idx = rng.integers(0, len(ex), size=(N_BOOT, len(ex)))
            boot = ex[idx].mean(axis=1) / q_ex[idx].mean(axis=1)
            lo, hi = np.percentile(boot, [2.5, 97.5])
            rows.append({"variant": variant, "change_start": int(start), "seeds": len(ex),
                         "excess": ex.mean(), "ql_excess": q_ex.mean(),
                         "ratio": ex.mean() / q_ex.mean(), "ratio_lo": lo, "ratio_hi": hi,
                         "pre": pre.mean(), "pre_ratio": pre.mean() / q_pre.mean()})
    OUT.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with (OUT / "goal.csv").open("w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(f"{r[k]:.4f}" if isinstance(r[k], float) else str(r[k]) for k in keys) + "\n")
    print("| row | t_ES | excess steps/episode | ratio to QL [95% paired bootstrap] | pre-change level / QL's |")
    print("|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["change_start"], r["ratio"])):
        print(f"| {r['variant']} | {r['change_start']} | {r['excess']:.1f} | {r['ratio']:.2f} "
              f"[{r['ratio_lo']:.2f}, {r['ratio_hi']:.2f}] | {r['pre_ratio']:.2f} |")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, start in zip(axes, sorted({r["change_start"] for r in rows}), strict=True):
        rs = sorted([r for r in rows if r["change_start"] == start], key=lambda r: r["ratio"])
        y = np.arange(len(rs))
        ax.errorbar([r["ratio"] for r in rs], y,
                    xerr=[[r["ratio"] - r["ratio_lo"] for r in rs], [r["ratio_hi"] - r["ratio"] for r in rs]],
                    fmt="o", capsize=3)
        ax.axvline(1.0, color="grey", lw=0.8)
        ax.axvline(0.5, color="tab:green", lw=0.8, ls="--")
        ax.set_yticks(y, [r["variant"] for r in rs])
        ax.set_xlabel("excess steps over the optimum / QL's (paired by seed)")
        ax.set_title(f"change at t_ES = {start}: 1000 episodes from t_ES")
    fig.tight_layout()
    fig.savefig(OUT / "goal.png", dpi=120)


if __name__ == "__main__":
    main()

"""What a reset does: how fast the affected states' greedy actions turn to the new optimum.

Runs QL, PD (the paper's detector), PD with the incoming-action reset, and the oracle
(resetting at the change start, at the closure, the first episode whose shortest path
differs, or at the change's end) on the paper room with the change at 1500, 20 seeds,
episodes 0..2500, with a Q-table snapshot after **every** episode from 1475 to 1775 (so
the few episodes around the closure, 1617, and the change's end, 1675, are seen) and
every 25 episodes after. For each snapshot and run: the share of the affected states
(ground truth) whose greedy choice is the optimal action after the change, **tie-aware**:
a state whose best Q-values tie (as right after a reset to the mean, when all do) counts
the chance that a uniform tie-break picks the optimum (1 / |ties| if it is among them),
not 0 or 1 by the lowest index. The figure shows the mean over runs with a 95%
percentile-bootstrap band over runs (2000 resamples, seed 0) and the closure and the
change's end marked. Writes docs/figures/fidelity/reset_effect.png and prints the table
(the same episodes as before, and the episodes around the closure).

    .venv/bin/python docs/scripts/reset_effect.py
    .venv/bin/python docs/scripts/reset_effect.py --seeds 3 --out /tmp/reset.png   # a quick look

The variants run one after another (20 runs at a time), so memory holds one variant's
snapshots (about 150 MB).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dynrl_cli.experiment.engine import Engine, WorldSpec  # noqa: E402
from dynrl_cli.experiment.spec import make_spec  # noqa: E402
from dynrl_cli.world.closure import closure_episode  # noqa: E402
from dynrl_cli.world.groundtruth import affected_states, optimal_actions  # noqa: E402
from dynrl_cli.world.layout import load_layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = load_layout(ROOT / "configs" / "layouts" / "paper.yaml")
START, DURATION, EPISODES = 1500, 175, 2500
SNAPS = tuple(range(START - 25, START + 275)) + tuple(range(START + 275, EPISODES, 25))
TABLE = (1475, 1575, 1610, 1615, 1617, 1618, 1620, 1625, 1630, 1640, 1675, 1676, 1680, 1700, 1775, 1875,
         2075, 2275, 2475)
VARIANTS = {
    "QL (no detector)": {"agent.method": "QL"},
    "PD (paper)": {"agent.method": "PD"},
    "PD, reset incoming too": {"agent.method": "PD", "detector.reset_target": "state_and_incoming"},
    "oracle at t_ES": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "start"},
    "oracle at the closure": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "closure"},
    "oracle at t_EE": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "end"},
}


def tie_aware_optimal(q: np.ndarray, optimal: np.ndarray) -> np.ndarray:
    """(..., S) the chance that a uniform tie-break among each state's best actions picks
    ``optimal`` (S,): 1 / |argmax set| when the optimum is in it, else 0. ``q``: (..., S, A)."""
    best = q.max(axis=-1, keepdims=True)
    ties = q == best
    idx = np.broadcast_to(np.asarray(optimal)[:, None], ties.shape[:-1] + (1,))
    hit = np.take_along_axis(ties, idx, axis=-1)[..., 0]
    return np.asarray(hit / ties.sum(axis=-1))


def band(x: np.ndarray, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Pointwise percentile-bootstrap band over runs of the mean of ``x`` (R, K)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.shape[0], (n_boot, x.shape[0]))
    means = x[idx].mean(axis=1)  # (B, K)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2], axis=0)
    return lo, hi


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "fidelity" / "reset_effect.png")
    a = ap.parse_args(argv)
    mask = affected_states(LAYOUT)
    after = optimal_actions(LAYOUT, 1.0)
    closure = closure_episode(LAYOUT, "extend", START, DURATION, 25.0)
    eng = Engine(WorldSpec(LAYOUT), n_slots=min(31, a.seeds))
    share: dict[str, np.ndarray] = {}
    for name, kw in VARIANTS.items():
        specs = [make_spec(f"{name}|{seed}", seed, {"episodes": EPISODES, "change.start_episode": START, **kw},
                           snapshot_episodes=SNAPS) for seed in range(a.seeds)]
        runs = sorted(eng.run(specs), key=lambda r: r.spec.seed)
        # (runs, K): mean over the affected states of the tie-aware optimality
        share[name] = np.array([tie_aware_optimal(r.snapshot_q[:, mask], after[mask]).mean(axis=1) for r in runs])
        del runs
    x = np.array(SNAPS)
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(12, 4.8), width_ratios=(3, 2))
    styles = ["-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (1, 1))]
    colors = ["black", "#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00"]
    top = max(float(s.mean(0).max()) for s in share.values())
    for axis, (lo_e, hi_e) in ((ax, (x[0], x[-1])), (zoom, (1600, 1700))):
        sel = (x >= lo_e) & (x <= hi_e)
        for (name, s), ls, c in zip(share.items(), styles, colors, strict=True):
            lo, hi = band(s[:, sel])
            axis.plot(x[sel], s.mean(0)[sel], linestyle=ls, color=c, linewidth=1.3, label=name)
            axis.fill_between(x[sel], lo, hi, color=c, alpha=0.15, linewidth=0)
        axis.axvspan(max(START, lo_e), min(START + DURATION, hi_e), color="0.92", zorder=0)
        if closure is not None:
            axis.axvline(closure, color="0.3", linestyle=(0, (1, 1)), linewidth=1.1,
                         label=f"closure (episode {closure})")
        axis.axvline(START + DURATION, color="0.3", linestyle=(0, (6, 2)), linewidth=0.9,
                     label=f"t_EE (episode {START + DURATION})")
        axis.set_ylim(0, min(1.0, max(0.5, 1.15 * top)))
        axis.grid(True, color="0.92", linewidth=0.6)
    ax.set_xlabel("episode (snapshots after every episode to 1775, then every 25)")
    zoom.set_xlabel("episode (every episode)")
    ax.set_ylabel("affected states choosing the new optimum\n(tie-aware: ties count 1 / |ties|)")
    zoom.set_title("episodes 1600-1700: the closure and t_EE", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"change at {START}, {a.seeds} runs, mean and 95% bootstrap band over runs", fontsize=10)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=120, bbox_inches="tight")
    cols = [SNAPS.index(e) for e in TABLE if e in SNAPS]
    print("| episode | " + " | ".join(str(SNAPS[i]) for i in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for name, s in share.items():
        print(f"| {name} | " + " | ".join(f"{s.mean(0)[i]:.2f}" for i in cols) + " |")


if __name__ == "__main__":
    main()

"""What a reset does: how fast the affected states' greedy actions turn to the new optimum.

Runs QL, PD (the paper's detector), PD with the incoming-action reset, and the oracle
(resetting at the change start, at the closure, the first episode whose shortest path
differs, or at the change's end) on
the paper room with the change at 1500, 20 seeds, episodes 0..2500, with Q-table
snapshots every 25 episodes from 1475 on; for each snapshot, the fraction of the
affected states (ground truth) whose greedy action equals their optimal action after
the change. Writes docs/figures/fidelity/reset_effect.png and prints the table.

    .venv/bin/python docs/scripts/reset_effect.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dynrl_cli.experiment.engine import Engine, WorldSpec  # noqa: E402
from dynrl_cli.experiment.spec import make_spec  # noqa: E402
from dynrl_cli.world.groundtruth import affected_states, optimal_actions  # noqa: E402
from dynrl_cli.world.layout import load_layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = load_layout(ROOT / "configs" / "layouts" / "paper.yaml")
SNAPS = tuple(range(1475, 2500, 25))
VARIANTS = {
    "QL (no detector)": {"agent.method": "QL"},
    "PD (paper)": {"agent.method": "PD"},
    "PD, reset incoming too": {"agent.method": "PD", "detector.reset_target": "state_and_incoming"},
    "oracle at t_ES": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "start"},
    "oracle at the closure": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "closure"},
    "oracle at t_EE": {"agent.method": "PD", "detector.kind": "oracle", "detector.oracle_at": "end"},
}


def main() -> None:
    mask = affected_states(LAYOUT)
    after = optimal_actions(LAYOUT, 1.0)
    specs = [make_spec(f"{name}|{seed}", seed, {"episodes": 2500, "change.start_episode": 1500, **kw},
                       snapshot_episodes=SNAPS)
             for name, kw in VARIANTS.items() for seed in range(20)]
    res = list(Engine(WorldSpec(LAYOUT), n_slots=31).run(specs))
    frac: dict[str, np.ndarray] = {}
    for name in VARIANTS:
        rs = [r for r in res if r.spec.key.split("|")[0] == name]
        greedy = np.array([r.snapshot_q.argmax(axis=2) for r in rs])  # (runs, K, S)
        ok = greedy[:, :, mask] == after[mask]
        frac[name] = ok.mean(axis=(0, 2))
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = ["-o", "--s", "-.^", ":v", "-x", "-D"]
    for (name, f), st in zip(frac.items(), styles, strict=True):
        ax.plot(SNAPS, f, st, ms=4, label=name, color="black" if name.startswith("QL") else None)
    ax.axvspan(1500, 1675, color="0.9")
    ax.set_xlabel("episode")
    ax.set_ylabel("affected states with the new optimal greedy action")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.set_title("change at 1500, 20 runs: how fast the policy turns")
    out = ROOT / "docs" / "figures" / "fidelity" / "reset_effect.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print("episode " + " ".join(f"{e:>6}" for e in SNAPS[::4]))
    for name, f in frac.items():
        print(f"{name:<24}" + " ".join(f"{v:6.2f}" for v in f[::4]))


if __name__ == "__main__":
    main()

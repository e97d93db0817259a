"""Synthetic results folders of any size, written without simulating: for tests and for
benchmarking the analysis (docs/metrics.md, "Large results folders").

A folder looks exactly like one of ``dynrl sweep``: ``config.yaml`` (a sweep with its
resolved base config), ``runs/<key>.parquet`` (the table's columns, one row per
episode, with a column per swept key) and ``snapshots/<key>.npz`` (Q-tables, per-state
detections and the detection log). The curves are drawn from a seeded generator: a
learning curve that falls towards a level, a bump after each change, Poisson detections
for PD that rise in the change window, and an entropy that decays and rises with the
change. They have the shape of real results, not their numbers.

    python -m dynrl_cli.analysis.synthetic OUT --settings 10        # 1,200 runs
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from dynrl_cli.analysis.common import DEFAULT_LAYOUT
from dynrl_cli.experiment import store

#: The swept key that multiplies the settings (a column, as a sweep adds it).
SETTING_KEY = "agent.alpha"


def _curves(rng: np.random.Generator, method: str, kind: str, start: int, duration: int, episodes: int,
            max_steps: int) -> dict[str, np.ndarray]:
    e = np.arange(episodes, dtype=np.float64)
    level = 22.0 + 800.0 * np.exp(-e / 250.0)
    if kind != "none":
        closure = start + int(0.5 * duration)
        after = e >= closure
        gain = 0.95 if method == "PD" else 1.0
        level = level + after * (75.0 + gain * 700.0 * np.exp(-(e - closure) / 300.0))
    steps = np.minimum(max_steps, np.maximum(1, rng.gamma(4.0, level / 4.0))).astype(np.int64)
    det = np.zeros(episodes, dtype=np.int64)
    if method == "PD":
        rate = np.full(episodes, 0.002)
        if kind != "none":
            rate[start:start + duration + 200] = 0.05
        det = rng.poisson(rate).astype(np.int64)
    ent = 0.25 + 0.7 * np.exp(-e / 600.0) + rng.normal(0.0, 0.01, episodes)
    if kind != "none":
        ent = ent + 0.2 * (e >= start) * np.exp(-np.maximum(0.0, e - start - duration) / 400.0)
    return {"steps": steps, "detections": det, "truncated": steps >= max_steps, "entropy": np.clip(ent, 0, 1)}


def write_synthetic(out: str | Path, *, seeds: int = 20, methods: Sequence[str] = ("QL", "PD"),
                    starts: Sequence[int] = (50, 500, 1500), settings: int = 1, episodes: int = 5000,
                    duration: int = 175, nochange: bool = False, seed: int = 0, snapshots: bool = True) -> int:
    """Write a results folder of len(methods) x (len(starts) [+ 1 no-change]) x settings x
    seeds runs; returns the number of runs. Runs depend only on (``seed``, their point and
    seed), so the same call writes the same folder."""
    from dynrl_cli.config import RunConfig
    from dynrl_cli.world.layout import load_layout
    from dynrl_cli.world.schedule import progress

    d = Path(out)
    layout = load_layout(DEFAULT_LAYOUT)
    base = RunConfig().model_dump(mode="json")
    base.update({"name": "synthetic", "episodes": episodes, "seeds": list(range(seeds))})
    base["world"]["layout"] = str(DEFAULT_LAYOUT)
    base["change"]["duration_episodes"] = duration
    values = [round(0.05 + 0.9 * i / max(1, settings), 6) for i in range(settings)]
    grid: dict[str, list[object]] = {"agent.method": list(methods), "change.start_episode": list(starts)}
    if settings > 1:
        grid[SETTING_KEY] = list(values)
    sweep = {"name": "synthetic", "contents": {"name": "synthetic", "base": "synthetic", "grid": grid,
                                               "seeds": list(range(seeds))}, "overrides": []}
    store.write_yaml({"dynrl_version": "synthetic", "sweep_hash": "synthetic", "sweep": sweep, "base": base},
                     store.config_path(d))
    kinds = [("extend", s) for s in starts] + ([("none", starts[-1] if starts else 1500)] if nochange else [])
    wall = {(k, s): np.array([layout.changing_segment(progress(k, int(x), s, duration, 500))[2]
                              for x in range(episodes)]) for k, s in set(kinds)}
    n = 0
    for value in values:
        for method in methods:
            for kind, start in kinds:
                h = hashlib.sha256(f"{method}|{kind}|{start}|{value}".encode()).hexdigest()[:12]
                for s in range(seeds):
                    key = f"{h}-s{s}"
                    rng = np.random.default_rng([seed, int(h[:8], 16), s])
                    c = _curves(rng, method, kind, start, duration, episodes, base["max_steps"])
                    cols: dict[str, pa.Array] = {
                        "run_key": pa.array([key] * episodes), "config_hash": pa.array([h] * episodes),
                        "method": pa.array([method] * episodes),
                        "detector": pa.array(["none" if method == "QL" else "macd"] * episodes),
                        "change_kind": pa.array([kind] * episodes),
                        "change_start": pa.array(np.full(episodes, start, dtype=np.int64)),
                        "change_duration": pa.array(np.full(episodes, duration, dtype=np.int64)),
                        "seed": pa.array(np.full(episodes, s, dtype=np.int64)),
                        "episode": pa.array(np.arange(episodes, dtype=np.int64)),
                        "steps": pa.array(c["steps"]), "detections": pa.array(c["detections"]),
                        "truncated": pa.array(c["truncated"]), "wall_end_x": pa.array(wall[(kind, start)]),
                        "entropy": pa.array(c["entropy"]),
                        "agent.method": pa.array([method] * episodes),
                        "change.start_episode": pa.array(np.full(episodes, start, dtype=np.int64)),
                    }
                    if settings > 1:
                        cols[SETTING_KEY] = pa.array(np.full(episodes, value))
                    store.write_table(pa.table(cols), d / store.RUNS / f"{key}.parquet")
                    if snapshots:
                        _write_snapshot(d, key, rng, c["detections"], kind, start, duration, episodes,
                                        layout.n_states)
                    n += 1
    return n


def _write_snapshot(d: Path, key: str, rng: np.random.Generator, det: np.ndarray, kind: str, start: int,
                    duration: int, episodes: int, n_states: int) -> None:
    eps = sorted({e for e in (start - 1, start + duration, episodes - 1) if 0 <= e < episodes}
                 if kind != "none" else {episodes - 1})
    best = rng.integers(0, 8, n_states)
    q = np.full((len(eps), n_states, 8), 5.0)
    q[:, np.arange(n_states), best] += 0.25
    ep_of = np.repeat(np.arange(episodes), det)
    events = np.stack([ep_of, rng.integers(0, n_states, ep_of.size)], axis=1).astype(np.int32)
    counts = np.stack([np.bincount(events[events[:, 0] <= e, 1], minlength=n_states) for e in eps])
    store.write_npz(d / store.SNAPSHOTS / f"{key}.npz", episodes=np.array(eps, dtype=np.int64), q=q,
                    detections=counts.astype(np.int64), events=events.reshape(-1, 2),
                    events_dropped=np.array(0, dtype=np.int64))


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Write a synthetic results folder (no simulation).")
    ap.add_argument("out", type=Path)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--settings", type=int, default=1, help=f"values of {SETTING_KEY} (multiplies the runs)")
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--nochange", action="store_true", help="add no-change runs of each method")
    ap.add_argument("--no-snapshots", action="store_true")
    a = ap.parse_args(argv)
    n = write_synthetic(a.out, seeds=a.seeds, settings=a.settings, episodes=a.episodes, nochange=a.nochange,
                        snapshots=not a.no_snapshots)
    print(f"{n} runs in {a.out}")


if __name__ == "__main__":
    main()

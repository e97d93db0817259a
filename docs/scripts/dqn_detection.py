"""The paper's detector on a deep agent: Stable-Baselines3 DQN in the room, watched by
:class:`dynrl_cli.sb3.EntropyDetectionCallback` (entropy-MACD per state cell, the paper's
defaults, on the Boltzmann policy of the Q-values at temperature 0.1).

Per seed, three runs of the same DQN (the static-room recipe of the deep-RL how-to):

- ``nochange``: the room never changes: every detection is a false alarm;
- ``change``: the wall closes the right-hand gap abruptly at episode ``--change``
  (the closure episode, the first whose shortest path differs, is that episode);
- ``react``: the same change, and on every detection the reaction
  ``BoostExploration(epsilon=0.5, steps=3000)``.

Measured: the detection delay (episodes from the closure to the first detection at or
after it), false alarms per 1000 episodes (the ``nochange`` runs), and the relearning
time, env steps from the closure until 10 consecutive episodes each reach the goal within
1.5x the post-change shortest path (in steps), paired by seed between ``react`` and
``change``. Each run's record is written to ``--out`` as it finishes (an interrupted run
of the script goes on from there); then the figure and the docs page are drawn from
the records.

    .venv/bin/python docs/scripts/dqn_detection.py            # the docs page: 10 seeds
    .venv/bin/python docs/scripts/dqn_detection.py --quick    # 2 seeds, shorter: a check
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "sb3-detection.md"
FIGURE = ROOT / "docs" / "figures" / "sb3" / "dqn_detection.png"
CONDITIONS = ("nochange", "change", "react")
WINDOW = 10  # consecutive goal-reaching episodes that count as relearned
SLACK = 1.5  # ... each within this factor of the post-change shortest path


N_ENVS = 8


def _dqn_kwargs(seed: int) -> dict[str, Any]:
    """The DQN of the static-room recipe (docs/howto/deep-rl.md)."""
    return {"learning_rate": 1e-3, "buffer_size": 20_000, "learning_starts": 1000,
            "batch_size": 64, "gamma": 0.95, "train_freq": 1, "gradient_steps": 2,
            "target_update_interval": 500, "exploration_final_eps": 0.05,
            "policy_kwargs": {"net_arch": [64, 64]}, "seed": seed, "device": "cpu"}


def run_one(seed: int, condition: str, change: int, episodes: int, max_steps: int,
            cap: int) -> dict[str, Any]:
    """One DQN run of ``episodes`` episodes (at most ``cap`` steps); its record."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    import dynrl_cli  # noqa: F401
    from dynrl_cli.sb3 import BoostExploration, EntropyDetectionCallback, NativeVecEnv

    torch.set_num_threads(1)
    kind = "none" if condition == "nochange" else "abrupt"
    # 8 sub-envs counting their episodes together: the change comes at the agent's
    # episode `change`, whichever sub-env runs it
    env = NativeVecEnv(gym.make_vec(
        "dynrl/DynamicPathPlanning-v0", num_envs=N_ENVS, vectorization_mode="vector_entry_point",
        schedule="shared", change_kind=kind, change_start_episode=change, obs_scale="unit",
        max_steps=max_steps))
    # epsilon falls from 1 to 0.05 over the first 6000 steps, as in the recipe's 20k-step run
    model = DQN("MlpPolicy", env, exploration_fraction=6000 / cap, **_dqn_kwargs(seed))
    watch = EntropyDetectionCallback(
        "macd", per="cell", temperature=0.1,
        reaction=BoostExploration(epsilon=0.5, steps=3000) if condition == "react" else None)

    class Episodes(BaseCallback):
        """Each ended episode's length and whether it reached the goal, by its number."""

        def __init__(self) -> None:
            super().__init__()
            self.ended: dict[int, tuple[int, bool]] = {}

        def _on_step(self) -> bool:
            for info, done, r in zip(self.locals["infos"], self.locals["dones"], self.locals["rewards"],
                                     strict=True):
                if done:
                    self.ended[int(info["dynrl/episode"])] = (int(info["steps"]), float(r) > 0)
            return not all(e in self.ended for e in range(episodes))

    eps = Episodes()
    t0 = time.process_time()
    model.learn(total_timesteps=cap, callback=CallbackList([eps, watch]))
    done = next((e for e in range(episodes) if e not in eps.ended), episodes)  # < episodes: the cap
    return {"seed": seed, "condition": condition, "change": change, "episodes": done,
            "lengths": [eps.ended[e][0] for e in range(done)],
            "reached": [eps.ended[e][1] for e in range(done)], "steps": model.num_timesteps,
            "detections": [[d.episode, d.step, d.cell] for d in watch.watch.detections],
            "samples": watch.watch.samples, "cpu_s": round(time.process_time() - t0, 1)}


def post_change_steps() -> float:
    """The shortest path after the change, in steps of 25 mm (the disc's centre)."""
    from dynrl_cli.world.closure import path_length
    from dynrl_cli.world.layout import DEFAULT_LAYOUT, load_layout

    return path_length(load_layout(DEFAULT_LAYOUT), 1.0, 25.0) / 25.0


def closure(change: int) -> int:
    from dynrl_cli.world.closure import closure_episode
    from dynrl_cli.world.layout import DEFAULT_LAYOUT, load_layout

    c = closure_episode(load_layout(DEFAULT_LAYOUT), "abrupt", change, 0, 25.0)
    assert c is not None
    return c


def relearn_steps(rec: dict[str, Any], closure_ep: int, limit: float) -> tuple[int, bool]:
    """Env steps spent in the episodes from the closure on until the first WINDOW
    consecutive episodes (by number) that all reached the goal within ``limit`` steps;
    (steps, True), or (the steps of all episodes from the closure on, False) if that never
    happened (censored)."""
    lengths, reached = rec["lengths"], rec["reached"]
    ok = [r and n <= limit for n, r in zip(lengths, reached, strict=True)]
    run = 0
    for e in range(closure_ep, len(lengths)):
        run = run + 1 if ok[e] else 0
        if run == WINDOW:
            return int(sum(lengths[closure_ep:e + 1])), True
    return int(sum(lengths[closure_ep:])), False


def _at(xs: list[int], i: int) -> float:
    return float(xs[i]) if i < len(xs) else math.nan


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def _run_and_write(seed: int, cond: str, path: Path, args: argparse.Namespace) -> str:
    t = time.time()
    rec = run_one(seed, cond, args.change, args.episodes, args.max_steps, args.cap)
    _write_json(path, rec)
    return (f"seed {seed} {cond}: {rec['episodes']} episodes, {rec['steps']} steps, "
            f"{len(rec['detections'])} detections, {time.time() - t:.0f} s")


def summarise(recs: list[dict[str, Any]], args: argparse.Namespace, command: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c_ep = closure(args.change)
    limit = SLACK * post_change_steps()
    seeds = sorted({r["seed"] for r in recs})
    by = {(r["seed"], r["condition"]): r for r in recs}
    delays, found = [], 0
    for s in seeds:
        r = by[(s, "change")]
        after = [d[0] for d in r["detections"] if d[0] >= c_ep]
        delays.append(after[0] - c_ep if after else None)
        found += bool(after)
    nc = [by[(s, "nochange")] for s in seeds]
    fa_rate = [1000 * len(r["detections"]) / r["episodes"] for r in nc]
    pre = [by[(s, "change")] for s in seeds]
    pre_rate = [1000 * sum(d[0] < c_ep for d in r["detections"]) / c_ep for r in pre]
    rel = {cond: [relearn_steps(by[(s, cond)], c_ep, limit) for s in seeds] for cond in ("change", "react")}
    diff = [a[0] - b[0] for a, b in zip(rel["change"], rel["react"], strict=True)]
    both = [k for k in range(len(seeds)) if rel["change"][k][1] and rel["react"][k][1]]
    faster = sum(diff[k] > 0 for k in both)
    if both:
        verdict = (f"in the {len(both)} seeds where both runs relearned, the reaction was faster in "
                   f"{faster}; over all seeds the paired difference (no reaction minus reaction) is "
                   "{mean_diff} steps on average (95 % bootstrap interval {lo} to {hi}; a censored run "
                   "counts as its lower bound)")
    else:
        verdict = ("no pair of runs relearned within the run (every relearning time is censored, "
                   "marked +): the comparison is between lower bounds and does not say whether the "
                   "reaction helps. The paired difference of those lower bounds (no reaction minus "
                   "reaction) is {mean_diff} steps on average (95 % bootstrap interval {lo} to {hi})")
    rng = np.random.default_rng(0)
    boot = [float(np.mean(rng.choice(diff, len(diff)))) for _ in range(10_000)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    cpu = sum(r["cpu_s"] for r in recs)

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    ax = axes[0]
    d_ok = [d for d in delays if d is not None]
    ax.plot(d_ok, np.arange(len(d_ok)), "o", color="C0")
    ax.set_xlabel("episodes from the closure to the first detection")
    ax.set_yticks([])
    ax.set_title(f"detection delay ({found}/{len(seeds)} seeds detect)")
    ax = axes[1]
    for a, b in zip(rel["change"], rel["react"], strict=True):
        ax.plot([0, 1], [a[0], b[0]], "-", color="0.6")
        ax.plot([0], [a[0]], "o" if a[1] else "x", color="C1")
        ax.plot([1], [b[0]], "o" if b[1] else "x", color="C2")
    ax.set_xticks([0, 1], ["no reaction", "boost exploration"])
    ax.set_xlim(-0.4, 1.4)
    ax.set_ylabel("steps from the closure to relearned")
    ax.set_title("relearning, paired by seed (x: censored)")
    ax = axes[2]
    span = range(-min(20, c_ep), args.episodes - c_ep)
    for cond, col in (("nochange", "0.5"), ("change", "C1"), ("react", "C2")):
        m = np.array([[_at(by[(s, cond)]["lengths"], c_ep + k) for k in span] for s in seeds], dtype=float)
        ax.plot(list(span), np.nanmedian(m, axis=0), color=col, label=cond, lw=1)
    ax.axvline(0, color="k", lw=0.5)
    ax.axhline(limit, color="k", lw=0.5, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel("episodes from the closure")
    ax.set_ylabel("episode length (median over seeds)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    tmp = FIGURE.with_name(FIGURE.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, FIGURE)

    def fmt(xs: list[Any]) -> str:
        return ", ".join("-" if x is None else str(x) for x in xs)

    rows = "\n".join(
        f"| {s} | {fmt([delays[k]])} | {len(by[(s, 'nochange')]['detections'])} / {by[(s, 'nochange')]['episodes']} "
        f"| {rel['change'][k][0]}{'' if rel['change'][k][1] else '+'} | {rel['react'][k][0]}"
        f"{'' if rel['react'][k][1] else '+'} | {diff[k]} |" for k, s in enumerate(seeds))
    med = float(np.median(d_ok)) if d_ok else math.nan
    text = PAGE_TEMPLATE.format(
        seeds=len(seeds), change=args.change, closure=c_ep, episodes=args.episodes,
        max_steps=args.max_steps, cap=args.cap, limit=f"{limit:.1f}", window=WINDOW,
        found=found, delays=fmt(delays), median=f"{med:.0f}",
        fa=f"{np.mean(fa_rate):.0f}", fa_lo=f"{min(fa_rate):.0f}", fa_hi=f"{max(fa_rate):.0f}",
        pre=f"{np.mean(pre_rate):.0f}", faster=faster, mean_diff=f"{np.mean(diff):.0f}",
        lo=f"{lo:.0f}", hi=f"{hi:.0f}", rows=rows, command=command, cpu=f"{cpu / 60:.0f}",
        quick=QUICK_NOTE if args.quick else "",
        verdict=verdict.format(mean_diff=f"{np.mean(diff):.0f}", lo=f"{lo:.0f}", hi=f"{hi:.0f}"),
        capped=", ".join(f"seed {r['seed']} {r['condition']} ({r['episodes']} episodes)"
                         for r in recs if r["episodes"] < args.episodes) or "none",
        samples=f"{np.mean([r['samples'] for r in recs]):.0f}")
    tmp_page = PAGE.with_suffix(".tmp")
    tmp_page.write_text(text)
    os.replace(tmp_page, PAGE)
    print(text)


QUICK_NOTE = """
!!! warning "A quick run"
    These numbers come from `--quick` (2 seeds, short runs): a check that the script
    works, not a measurement. Run the command below without `--quick` for the page.
"""

PAGE_TEMPLATE = """# The detector on a deep agent: DQN

The paper's detector watches a tabular learner. Here it watches Stable-Baselines3's DQN
through [`EntropyDetectionCallback`][dynrl_cli.sb3.EntropyDetectionCallback]: on every
greedy step the entropy of the Boltzmann policy of the Q-network's values (temperature
0.1, normalised to [0, 1]) in the state the agent acted in goes to the entropy-MACD
detector of that state's 20 x 20 cell, with the paper's defaults (theta_t 5, theta_m
0.01, EMAs 12 and 26, signal 9). The numbers below are measured, not assumed.
{quick}
## Setup

- The DQN of the [static-room recipe](howto/deep-rl.md#dqn) on 8 sub-envs of the native
  vector env sharing one schedule (observations in [0, 1], `max_steps={max_steps}`,
  epsilon from 1 to 0.05 over the first 6000 steps), {seeds} seeds, {episodes} episodes
  per run (at most {cap} steps).
- `change`: the wall closes the right-hand gap abruptly at episode {change}; the closure
  (the first episode whose shortest path differs) is episode {closure}. `nochange`: the
  same runs in the room that never changes. `react`: the change, and on each detection
  `BoostExploration(epsilon=0.5, steps=3000)` (epsilon back up to 0.5, falling to the
  schedule's 0.05 over 3000 steps).
- Relearned: {window} consecutive episodes, each reaching the goal within {limit} steps
  (1.5 x the post-change shortest path of the disc's centre, in 25 mm steps). Relearning
  time: env steps from the closure until then; a run that never relearns counts its
  steps to its end (marked +, a lower bound).

## Results

![Detection delay, paired relearning and episode lengths](figures/sb3/dqn_detection.png)

- **Detection delay:** {found} of {seeds} runs detect at or after the closure; delays
  (episodes after the closure, per seed): {delays}; median {median}.
- **False alarms:** {fa} detections per 1000 episodes on the no-change runs (per seed
  {fa_lo} to {fa_hi}); before the closure in the change runs, {pre} per 1000 episodes.
  About {samples} entropy samples per run feed the detectors.
- **The reaction:** {verdict}.
- Runs that stopped at the step cap before their last episode: {capped}.

| seed | delay | false alarms / episodes (no change) | relearning, no reaction | with reaction | difference |
|---:|---:|---:|---:|---:|---:|
{rows}

## Regenerate

```bash
{command}
```

About {cpu} min of CPU in the training loops of all runs (the runs took 30 min on a
shared 2-core machine with `--jobs 3`). Each run's record is kept in the output folder
(`--out`), so an interrupted run goes on where it stopped.
"""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 seeds, short runs: a check")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--change", type=int, default=150, help="episode of the abrupt change")
    ap.add_argument("--episodes", type=int, default=250, help="episodes per run")
    ap.add_argument("--max-steps", type=int, default=200)
    ap.add_argument("--cap", type=int, default=40_000, help="most steps per run")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (processes)")
    ap.add_argument("--summarise-only", action="store_true",
                    help="draw the page from the seeds whose three runs are done; run nothing")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "dqn_detection")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.change, args.episodes, args.cap = 2, 100, 160, 40_000
    if not 0 < args.change < args.episodes:
        sys.exit("error: --change must lie between 0 and --episodes")
    args.out.mkdir(parents=True, exist_ok=True)
    todo = []
    for seed in range(args.seeds):
        for cond in CONDITIONS:
            path = args.out / f"{cond}-{seed}-{args.change}-{args.episodes}-{args.max_steps}-{args.cap}.json"
            if not path.exists():
                todo.append((seed, cond, path))
    if args.summarise_only:
        todo = []
    if args.jobs > 1 and len(todo) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.jobs) as pool:
            futs = [pool.submit(_run_and_write, s, c, p, args) for s, c, p in todo]
            for f in futs:
                print(f.result(), flush=True)
    else:
        for s, c, p in todo:
            print(_run_and_write(s, c, p, args), flush=True)
    paths = {(s, c): args.out / f"{c}-{s}-{args.change}-{args.episodes}-{args.max_steps}-{args.cap}.json"
             for s in range(args.seeds) for c in CONDITIONS}
    done = [s for s in range(args.seeds) if all(paths[(s, c)].exists() for c in CONDITIONS)]
    if not done:
        sys.exit("error: no seed has its three runs yet")
    recs = [json.loads(paths[(s, c)].read_text()) for s in done for c in CONDITIONS]
    cmd = "python docs/scripts/dqn_detection.py" + (" --quick" if args.quick else "")
    if not args.quick:
        cmd += (f" --seeds {args.seeds} --change {args.change} --episodes {args.episodes}"
                f" --max-steps {args.max_steps} --cap {args.cap} --jobs {args.jobs}")
    summarise(recs, args, cmd)


if __name__ == "__main__":
    main()

"""Trajectories of a learned Q-table, computed before any figure is drawn: figures get
them as data (:class:`Rollout`) and never simulate.

Two policies are followed from the start state with the Q-table frozen:

- *greedy*: argmax Q, no heading noise: the route the table prefers;
- *behaviour*: the Boltzmann policy at the runs' temperature with the runs' heading
  noise, as the agent behaves (without learning on the way).

The greedy path can hide how undecided the table is; :attr:`Rollout.margin` is the
difference of the two best Q-values of the start state.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.analysis import worldfacts as W
from dynrl_cli.analysis.groups import Group
from dynrl_cli.analysis.loading import Results


@dataclass(frozen=True)
class Rollout:
    """One trajectory of a frozen Q-table."""

    policy: str
    """``greedy`` or ``behaviour`` (Boltzmann with heading noise)."""
    xy: np.ndarray
    """(N, 2) agent-centre positions, mm, from the start."""
    reached: bool
    max_steps: int

    @property
    def steps(self) -> int:
        return len(self.xy) - 1

    def outcome(self) -> str:
        return f"goal in {self.steps} steps" if self.reached else f"no goal in {self.max_steps} steps"


def _settings(res: Results) -> dict[str, Any]:
    for node in (res.config.get("config"), res.config.get("base"), res.config):
        if isinstance(node, dict) and isinstance(node.get("agent"), dict):
            return node
    return {}


def start_margin(q: np.ndarray, state: int) -> float:
    """Q-value of the best action of ``state`` minus that of the second best."""
    row = np.sort(np.asarray(q[state], dtype=np.float64))
    return float(row[-1] - row[-2]) if row.size >= 2 else float("nan")


def rollout(res: Results, g: Group, q: np.ndarray, episode: int, max_steps: int, *,
            policy: str = "greedy", seed: int = 0, layout_path: Path | None = None) -> tuple[Rollout, int]:
    """Follow ``q`` (shape (S, A)) from the start with the room as in ``episode``.

    Args:
        policy: ``greedy`` (argmax Q, no heading noise) or ``behaviour`` (Boltzmann at
            ``agent.tau`` with ``world.heading_noise_rad``, draws from ``default_rng(seed)``).
        layout_path: the runs' layout (default: the group's, else the results').

    Returns:
        (rollout, start state).
    """
    from dynrl_cli.agents.qlearning import boltzmann_probs
    from dynrl_cli.env import DynamicPathPlanningEnv

    cfg = _settings(res)
    tau = float((cfg.get("agent") or {}).get("tau", 0.1))
    noise = float(res.world.get("heading_noise_rad", 0.1)) if policy == "behaviour" else 0.0
    env = DynamicPathPlanningEnv(
        layout=layout_path or g.layout_path or res.layout_path, heading_noise_rad=noise,
        change_start_episode=g.start, change_duration_episodes=g.duration, change_kind=g.kind,
        max_steps=max_steps, step_mm=res.step_mm, agent_radius_mm=res.radius)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed, options={"episode": episode})
    first = int(info["state"])
    xy, reached = [obs], False
    for _ in range(max_steps):
        row = np.asarray(q[info["state"]], dtype=np.float64)
        a = int(np.argmax(row)) if policy == "greedy" else int(rng.choice(row.size, p=boltzmann_probs(row, tau)))
        obs, _r, terminated, truncated, info = env.step(a)
        xy.append(obs)
        if terminated or truncated:
            reached = bool(terminated)
            break
    env.close()
    return Rollout(policy, np.array(xy), reached, max_steps), first


def greedy_trajectory(res: Results, g: Group, q: np.ndarray, episode: int, max_steps: int
                      ) -> tuple[np.ndarray, bool]:
    """Follow argmax Q without heading noise (:func:`rollout`); returns (xy, reached)."""
    r, _ = rollout(res, g, q, episode, max_steps)
    return r.xy, r.reached


@dataclass(frozen=True)
class Panel:
    """What one panel of fig. 1 shows: the room at a progress and the rollouts of one snapshot."""

    after: bool
    progress: float
    episode: int | None
    rollouts: tuple[Rollout, ...]
    margin: float
    """Start state's best minus second-best Q-value (NaN without a snapshot)."""
    length_mm: float


@dataclass(frozen=True)
class LayoutFigure:
    """The data of fig. 1: the room of the source group and its two panels."""

    layout_path: Path
    source: str
    seed: int
    panels: tuple[Panel, ...]


def fig1_source(groups: Sequence[Group]) -> Group:
    """The group fig. 1 follows: the latest PD (macd, extend if any) change, else any group."""
    changing = [g for g in groups if g.changes]
    return max(changing or list(groups),
               key=lambda g: (g.method == "PD", g.detector == "macd", g.kind == "extend", g.start))


def fig1_data(res: Results, groups: Sequence[Group], max_steps: int, seed: int = 0) -> LayoutFigure:
    """Greedy and behaviour rollouts of the first seed of :func:`fig1_source`, from its
    last snapshot before the change and its last snapshot at or after the change end,
    in that group's own room."""
    src = fig1_source(groups)
    lp = src.layout_path or res.layout_path
    # the snapshot file's contents are in the key: another folder may hold a run of the
    # same key (the same config) with other Q-values, and a run made again is the same
    snap = res.snapshot_path(src.run_keys[0])
    try:
        ident = hashlib.blake2b(snap.read_bytes(), digest_size=16).hexdigest()
    except OSError:
        ident = ""
    room = lp.read_text() if lp.is_file() else str(lp)
    key = {"run_key": src.run_keys[0], "snapshot_blake2b": ident,
           "layout_file_sha256": hashlib.sha256(room.encode()).hexdigest()[:32], "max_steps": int(max_steps),
           "seed": int(seed)}
    return res.facts.answer("fig1", key, lambda: _fig1_data(res, src, lp, max_steps, seed), _encode_fig1,
                            lambda a: _decode_fig1(a, lp))


def _encode_fig1(f: LayoutFigure) -> dict[str, Any]:
    def roll(r: Rollout) -> dict[str, Any]:
        xy = np.asarray(r.xy)
        return {"policy": r.policy, "reached": bool(r.reached), "max_steps": int(r.max_steps),
                "xy_dtype": str(xy.dtype), "xy_mm": [[W.num(v) for v in p] for p in xy.tolist()]}

    return {"source": f.source, "seed": int(f.seed),
            "panels": [{"after": p.after, "progress": W.num(p.progress), "episode": p.episode,
                        "margin": W.num(p.margin), "length_mm": W.num(p.length_mm),
                        "rollouts": [roll(r) for r in p.rollouts]} for p in f.panels]}


def _decode_fig1(a: dict[str, Any], lp: Path) -> LayoutFigure:
    def roll(r: dict[str, Any]) -> Rollout:
        xy = np.array([[W.unnum(v) for v in p] for p in r["xy_mm"]], dtype=r["xy_dtype"]).reshape(-1, 2)
        return Rollout(str(r["policy"]), xy, bool(r["reached"]), int(r["max_steps"]))

    panels = tuple(Panel(bool(p["after"]), W.unnum(p["progress"]), None if p["episode"] is None else int(p["episode"]),
                         tuple(roll(r) for r in p["rollouts"]), W.unnum(p["margin"]), W.unnum(p["length_mm"]))
                   for p in a["panels"])
    return LayoutFigure(lp, str(a["source"]), int(a["seed"]), panels)


def _fig1_data(res: Results, src: Group, lp: Path, max_steps: int, seed: int) -> LayoutFigure:
    snap = res.snapshot(src.run_keys[0])
    lb, la = res.optimal_lengths(src.kind if src.changes else "none", src.layout_path)
    panels = []
    for after in (False, True):
        rolls: list[Rollout] = []
        margin, ep = float("nan"), None
        if snap is not None and (src.changes or not after):
            eps = snap["episodes"]
            cand = [i for i, e in enumerate(eps) if (e >= src.end if after else e < src.start)]
            if cand:
                k = cand[-1]
                ep = int(eps[k])
                room_ep = ep + 1 if after else ep
                for policy in ("greedy", "behaviour"):
                    r, first = rollout(res, src, snap["q"][k], room_ep, max_steps, policy=policy, seed=seed,
                                       layout_path=lp)
                    rolls.append(r)
                margin = start_margin(snap["q"][k], first)
        panels.append(Panel(after, 1.0 if after else 0.0, ep, tuple(rolls), margin, la if after else lb))
    return LayoutFigure(lp, f"{src.method}" + ("" if src.paper else f" {src.detector}"),
                        int(src.seeds[0]), tuple(panels))

"""``dynrl bench``: the batch engine against a straightforward reference loop, side by side.

The reference is the design the engine replaces, written competently: one Pymunk space
of walls per run, every agent move made with Pymunk's Python API (the same query-based
move, :meth:`~dynrl_cli.world.physics.ContactSpace.move`, without the engine's free-move
shortcut), the agent and the detector in plain Python with lists. It draws its random
numbers from the same per-run streams, in the same blocks, so the two should give the
same episodes, bit for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynrl_cli.experiment.engine import RNG_BLOCK, Engine, WorldSpec, run_streams
from dynrl_cli.experiment.runner import peak_rss_mb
from dynrl_cli.experiment.spec import RunSpec, make_spec
from dynrl_cli.world.layout import GOAL_REWARD, Layout
from dynrl_cli.world.physics import MAX_SLOTS, ContactSpace
from dynrl_cli.world.schedule import progress


def _entropy(q: list[float], tau: float) -> float:
    m = max(q)
    ex = [math.exp((v - m) / tau) for v in q]
    z = sum(ex)
    logz = math.log(z)
    h = 0.0
    for v, e in zip(q, ex, strict=True):
        p = e / z
        if p > 0.0:
            h -= p * ((v - m) / tau - logz)
    return min(1.0, max(0.0, h / math.log(len(q))))


class _RefDetector:
    """The paper's entropy-MACD rule (its section 3), in plain Python, for one state."""

    __slots__ = ("nsamp", "n", "es", "el", "prev", "below", "hist")

    def __init__(self) -> None:
        self.nsamp = 0
        self.n = 0
        self.es = self.el = self.prev = 0.0
        self.below = False
        self.hist: list[float] = []

    def update(self, h: float, spec: RunSpec) -> bool:
        self.nsamp += 1
        d = spec.detector
        if self.nsamp < d.theta_t:
            return False
        self.nsamp = 0
        ks, kl = 2.0 / (d.ema_short + 1.0), 2.0 / (d.ema_long + 1.0)
        if self.n == 0:
            self.es = self.el = h
        else:
            self.es = (1.0 - ks) * self.es + ks * h
            self.el = (1.0 - kl) * self.el + kl * h
        macd = self.es - self.el
        self.n += 1
        self.hist.append(macd)
        if len(self.hist) > d.signal:
            self.hist.pop(0)
        hit = False
        if self.n >= d.signal:
            sig = sum(self.hist) / d.signal
            hit = self.below and macd > sig and macd < 0.0 and macd - self.prev > d.theta_m
            self.below = macd < sig
        self.prev = macd
        return hit


def reference_run(world: WorldSpec, spec: RunSpec) -> np.ndarray:
    """Steps per episode of one run with the straightforward loop (method QL or PD with the
    paper's detector options)."""
    lay: Layout = world.layout
    space = ContactSpace(lay, 1, world.radius_mm)
    c0 = lay.changing_segment(0.0)
    nx, ny = lay.grid.nx, lay.grid.ny
    w, h = lay.room.width, lay.room.height
    g = lay.goal
    q = [[spec.agent.q_init] * 8 for _ in range(nx * ny)]
    dets = [_RefDetector() for _ in range(nx * ny)]
    ru, rn = run_streams(spec.seed)
    unif: list[float] = []
    norm: list[float] = []
    cursor = RNG_BLOCK
    steps_out = np.zeros(spec.episodes, dtype=np.int64)
    tau, alpha, gamma = spec.agent.tau, spec.agent.alpha, spec.agent.gamma
    ch, sigma = spec.change, spec.world.heading_noise_rad
    last_wall = (c0[2], c0[3])
    for ep in range(spec.episodes):
        cw = lay.changing_segment(progress(ch.kind, ep, ch.start_episode,
                                           ch.duration_episodes))
        if (cw[2], cw[3]) != last_wall:
            space.set_changing_wall(0, cw)
            last_wall = (cw[2], cw[3])
        x, y = lay.start
        steps = 0
        while True:
            if cursor >= RNG_BLOCK:
                unif = ru.random(RNG_BLOCK).tolist()
                norm = rn.standard_normal(RNG_BLOCK).tolist()
                cursor = 0
            u, z = unif[cursor], norm[cursor]
            cursor += 1
            s = min(ny - 1, max(0, int(y * ny / h))) * nx + min(nx - 1, max(0, int(x * nx / w)))
            qs = q[s]
            m = max(qs)
            ex = [math.exp((v - m) / tau) for v in qs]
            thresh = u * sum(ex)
            a, c = 7, 0.0
            for i, e in enumerate(ex):
                c += e
                if thresh < c:
                    a = i
                    break
            theta = a * (2.0 * math.pi / 8) + sigma * z
            dx, dy = world.step_mm * math.cos(theta), world.step_mm * math.sin(theta)
            x, y = space.move(0, x, y, dx, dy)
            greedy = qs[a] >= m
            reached = g.x_min <= x <= g.x_max and g.y_min <= y <= g.y_max
            s2 = min(ny - 1, max(0, int(y * ny / h))) * nx + min(nx - 1, max(0, int(x * nx / w)))
            target = GOAL_REWARD if reached else gamma * max(q[s2])
            qs[a] += alpha * (target - qs[a])
            steps += 1
            if spec.method == "PD" and greedy and dets[s].update(_entropy(qs, tau), spec):
                mean = sum(qs) / 8.0
                q[s] = [mean] * 8
            if reached or steps >= spec.max_steps:
                break
        steps_out[ep] = steps
    return steps_out


@dataclass
class BenchResult:
    runs: int
    episodes: int
    engine_steps: int
    engine_s: float
    reference_steps: int
    reference_s: float
    engine_mean_steps: float
    reference_mean_steps: float
    mean_diff_se: float
    identical_runs: int
    peak_rss_mb: float
    warmup_s: float

    @property
    def engine_rate(self) -> float:
        return self.engine_steps / self.engine_s

    @property
    def reference_rate(self) -> float:
        return self.reference_steps / self.reference_s

    @property
    def ratio(self) -> float:
        return self.engine_rate / self.reference_rate

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d.update(engine_steps_per_s=self.engine_rate, reference_steps_per_s=self.reference_rate,
                 ratio=self.ratio)
        return d


def bench_specs(runs: int, episodes: int) -> list[RunSpec]:
    """The benchmark workload: PD on the paper room, the change in the middle."""
    start = episodes // 2
    return [make_spec(f"bench-{s}", s, {"episodes": episodes, "agent.method": "PD",
                                        "change.start_episode": start,
                                        "change.duration_episodes": max(1, episodes // 4)})
            for s in range(runs)]


def paper_world() -> WorldSpec:
    """The benchmark's world: the paper room shipped with the package."""
    from dynrl_cli.world.layout import DEFAULT_LAYOUT, load_layout

    return WorldSpec(load_layout(DEFAULT_LAYOUT))


def run_bench(world: WorldSpec, runs: int, episodes: int, reference_runs: int | None = None
              ) -> BenchResult:
    """Time the engine and the reference loop on the same workload, one after the other.

    The engine runs first after a small warm-up (numba compilation, cached on disk).
    ``reference_runs`` limits the reference to the first runs (its rate is per step, so a
    subset measures it fairly); the default runs all of them.
    """
    t0 = time.perf_counter()
    list(Engine(world, n_slots=1).run(bench_specs(1, 2)))
    warm = time.perf_counter() - t0
    specs = bench_specs(runs, episodes)
    eng = Engine(world, n_slots=min(MAX_SLOTS, runs))
    t0 = time.perf_counter()
    eres = {r.spec.key: r.steps for r in eng.run(specs)}
    t_eng = time.perf_counter() - t0
    rss = peak_rss_mb()
    ref_specs = specs[: reference_runs or runs]
    t0 = time.perf_counter()
    rres = {s.key: reference_run(world, s) for s in ref_specs}
    t_ref = time.perf_counter() - t0
    e_means = np.array([eres[s.key].mean() for s in ref_specs])
    r_means = np.array([rres[s.key].mean() for s in ref_specs])
    se = math.sqrt((e_means.var(ddof=1) + r_means.var(ddof=1)) / len(ref_specs)) \
        if len(ref_specs) > 1 else float("nan")
    diff = abs(e_means.mean() - r_means.mean())
    return BenchResult(
        runs=runs, episodes=episodes,
        engine_steps=int(sum(int(v.sum()) for v in eres.values())), engine_s=t_eng,
        reference_steps=int(sum(int(v.sum()) for v in rres.values())), reference_s=t_ref,
        engine_mean_steps=float(e_means.mean()), reference_mean_steps=float(r_means.mean()),
        mean_diff_se=float(diff / se) if se and se > 0 else 0.0,
        identical_runs=sum(int(np.array_equal(eres[s.key], rres[s.key])) for s in ref_specs),
        peak_rss_mb=rss, warmup_s=warm,
    )


def median_pair(world: WorldSpec, runs: int, episodes: int, reference_runs: int | None, repeat: int,
                on_pair: Callable[[int, BenchResult], None] | None = None
                ) -> tuple[BenchResult, list[float]]:
    """``repeat`` side-by-side pairs of :func:`run_bench`: the median pair (by ratio) and
    every pair's ratio, in order; ``on_pair(i, pair)`` is told each pair as it ends."""
    pairs = []
    for i in range(repeat):
        pairs.append(run_bench(world, runs, episodes, reference_runs))
        if on_pair is not None:
            on_pair(i, pairs[-1])
    ratios = [p.ratio for p in pairs]
    return sorted(pairs, key=lambda p: p.ratio)[(repeat - 1) // 2], ratios


def scaling(world: WorldSpec, sizes: list[int], episodes: int) -> list[dict[str, float]]:
    """Engine wall time and cost per step for sweeps of ``sizes`` runs (one process)."""
    rows = []
    for n in sizes:
        specs = bench_specs(n, episodes)
        eng = Engine(world, n_slots=min(MAX_SLOTS, n))
        t0 = time.perf_counter()
        steps = sum(int(r.steps.sum()) for r in eng.run(specs))
        dt = time.perf_counter() - t0
        rows.append({"runs": n, "episodes": episodes, "steps": steps, "seconds": dt,
                     "us_per_step": dt / steps * 1e6, "s_per_run": dt / n})
    return rows

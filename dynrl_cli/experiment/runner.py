"""From a validated config to results on disk: build the runs, drive the engine, write.

A *run* is one seed of one resolved config. Its key is ``<config hash>-s<seed>``; the
hash covers everything that determines the run except the seed (the layout by
content), so a key names the same computation on any machine.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from dynrl_cli import __version__
from dynrl_cli.config import RunConfig, config_hash, resolve_layout_path
from dynrl_cli.experiment import store, warmup
from dynrl_cli.experiment.engine import Engine, RunResult, RunSpec, WorldSpec
from dynrl_cli.world.layout import Layout, LayoutError, load_layout, validate_layout
from dynrl_cli.world.physics import MAX_SLOTS


@dataclass(frozen=True)
class PreparedRun:
    """One run ready for the engine: its spec, its world, and its table's extra columns."""

    spec: RunSpec
    world: WorldSpec
    columns: tuple[tuple[str, Any], ...] = ()
    config_hash: str = ""
    world_key: str = ""
    config_json: str = ""  # the resolved config, for the Parquet file's metadata

    @property
    def key(self) -> str:
        return self.spec.key

    def metadata(self) -> dict[str, str]:
        """Key-value metadata of the run's Parquet file: its resolved config (JSON)."""
        return {store.CONFIG_METADATA_KEY: self.config_json} if self.config_json else {}


@dataclass
class PreparedConfig:
    """A resolved config with its layout loaded and checked."""

    cfg: RunConfig
    layout_path: Path
    layout_text: str
    layout: Layout
    hash: str
    columns: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    def world(self) -> WorldSpec:
        w = self.cfg.world
        return WorldSpec(self.layout, w.step_mm, w.agent_radius_mm, w.substeps,
                         w.collision_slop_mm)

    def runs(self) -> list[PreparedRun]:
        world = self.world()
        w = self.cfg.world
        wkey = hashlib.sha256(repr((self.layout_text, w.step_mm, w.agent_radius_mm,
                                    w.substeps, w.collision_slop_mm)).encode()).hexdigest()
        cfg_json = json.dumps(self.resolved(), sort_keys=True)
        return [PreparedRun(spec_for(self.cfg, seed, f"{self.hash}-s{seed}"), world,
                            self.columns, self.hash, wkey, cfg_json) for seed in self.cfg.seeds]

    def resolved(self) -> dict[str, Any]:
        """The config as saved with results: defaults filled in, layout path resolved."""
        d = self.cfg.model_dump(mode="json")
        d["world"]["layout"] = str(self.layout_path)
        return d


def prepare(cfg: RunConfig, base_dir: Path, columns: Sequence[tuple[str, Any]] = ()
            ) -> PreparedConfig:
    """Load and check the layout of ``cfg``; raises LayoutError with a clear message."""
    lp = resolve_layout_path(cfg, base_dir)
    layout = load_layout(lp)
    validate_layout(layout, cfg.world.agent_radius_mm, where=f"layout {lp.name}")
    if cfg.change.kind == "goal" and layout.goal_after is None:
        raise LayoutError(f"layout {lp.name}: change.kind goal needs a goal_after area in the layout")
    text = lp.read_text()
    return PreparedConfig(cfg, lp, text, layout, config_hash(cfg, text), tuple(columns))


def spec_for(cfg: RunConfig, seed: int, key: str) -> RunSpec:
    a, d, c, rx = cfg.agent, cfg.detector, cfg.change, cfg.reaction
    return RunSpec(
        key=key, seed=seed, episodes=cfg.episodes, max_steps=cfg.max_steps,
        method=a.method, alpha=a.alpha, tau=a.tau, gamma=a.gamma, q_init=a.q_init,
        theta_t=d.theta_t, theta_m=d.theta_m, ema_short=d.ema_short, ema_long=d.ema_long,
        signal=d.signal, signal_kind=d.signal_kind, feed=d.feed,
        reset_history=d.reset_history, change_kind=c.kind, change_start=c.start_episode,
        change_duration=c.duration_episodes, change_hold=c.hold_episodes,
        detector_kind=d.kind, sample=d.sample, reset_target=d.reset_target,
        period=d.period_episodes, ph_min_instances=d.page_hinkley.min_instances,
        ph_delta=d.page_hinkley.delta, ph_threshold=d.page_hinkley.threshold,
        ph_alpha=d.page_hinkley.alpha, ph_mode=d.page_hinkley.mode, adwin_delta=d.adwin.delta,
        adwin_clock=d.adwin.clock, adwin_min_window=d.adwin.min_window_length,
        adwin_grace=d.adwin.grace_period, adwin_direction=d.adwin.direction,
        oracle_at=d.oracle_at, entropy=d.entropy,
        planning_steps=a.planning_steps, kappa=a.kappa, goal_target=a.goal_target,
        react_reset=rx.reset, react_scope=rx.scope, react_radius=rx.radius,
        react_boost_tau=rx.boost_tau, react_bonus_kappa=rx.bonus_kappa,
        react_duration=rx.duration, react_unit=rx.duration_unit,
        react_replan_steps=rx.replan_steps, react_replan_theta=rx.replan_theta,
        react_plan_steps=rx.plan_steps, react_plan_episodes=rx.plan_episodes,
        heading_noise_rad=cfg.world.heading_noise_rad,
        snapshot_episodes=tuple(cfg.snapshot_episodes()),
    )


def detector_name(spec: RunSpec) -> str:
    """The detector a run used: the spec's detector kind for PD, else ``"none"``."""
    return spec.detector_kind if spec.method == "PD" else "none"


def result_table(res: RunResult, config_hash: str,
                 columns: Sequence[tuple[str, Any]] = ()) -> pa.Table:
    """The per-episode table of one run (see :data:`store.BASE_SCHEMA`), plus ``columns``
    (constant per run, e.g. the swept keys of a sweep)."""
    s = res.spec
    n = len(res.steps)
    data: dict[str, Any] = {
        "run_key": pa.array([s.key] * n, pa.string()),
        "config_hash": pa.array([config_hash] * n, pa.string()),
        "method": pa.array([s.method] * n, pa.string()),
        "detector": pa.array([detector_name(s)] * n, pa.string()),
        "change_kind": pa.array([s.change_kind] * n, pa.string()),
        "change_start": pa.array(np.full(n, s.change_start, dtype=np.int64)),
        "change_duration": pa.array(np.full(n, s.change_duration, dtype=np.int64)),
        "seed": pa.array(np.full(n, s.seed, dtype=np.int64)),
        "episode": pa.array(np.arange(n, dtype=np.int64)),
        "steps": pa.array(res.steps.astype(np.int64)),
        "detections": pa.array(res.detections.astype(np.int64)),
        "truncated": pa.array(res.truncated.astype(bool)),
        "wall_end_x": pa.array(res.wall_end_x.astype(np.float64)),
        "entropy": pa.array(res.entropy.astype(np.float64)),
    }
    for name, value in columns:
        data[name] = pa.array([value] * n)
    return pa.table(data)


def write_result(out: Path, res: RunResult, config_hash: str,
                 columns: Sequence[tuple[str, Any]] = (),
                 metadata: dict[str, str] | None = None) -> None:
    """Write one finished run: snapshots first, the Parquet (the completion mark) last.

    ``metadata`` goes into the Parquet file's key-value metadata (the resolved config,
    see :meth:`PreparedRun.metadata`)."""
    store.write_npz(store.snapshot_path(out, res.spec.key),
                    episodes=np.array(res.snapshot_episodes, dtype=np.int64),
                    q=res.snapshot_q, detections=res.snapshot_detections,
                    events=res.events, events_dropped=np.array(res.events_dropped))
    table = result_table(res, config_hash, columns)
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    store.write_table(table, store.run_path(out, res.spec.key))


#: The RunSpec fields only a detector reads: method QL runs none, so a QL run's records do
#: not depend on them (``tests/test_engine.py`` checks each one).
DETECTOR_FIELDS = ("theta_t", "theta_m", "ema_short", "ema_long", "signal", "signal_kind",
                   "feed", "reset_history", "detector_kind", "sample", "reset_target", "period",
                   "ph_min_instances", "ph_delta", "ph_threshold", "ph_alpha", "ph_mode",
                   "adwin_delta", "adwin_clock", "adwin_min_window", "adwin_grace",
                   "adwin_direction", "oracle_at")
#: The RunSpec fields only method PD reads besides DETECTOR_FIELDS: the detector's input
#: scale and the reaction to a detection.
REACTION_FIELDS = ("entropy", "react_reset", "react_scope", "react_radius", "react_boost_tau",
                   "react_bonus_kappa", "react_duration", "react_unit", "react_replan_steps",
                   "react_replan_theta", "react_plan_steps", "react_plan_episodes")
#: The RunSpec fields only Dyna-Q and Dyna-Q+ read.
PLANNING_FIELDS = ("planning_steps", "kappa")
_BLANK = RunSpec(key="", seed=0)


def identity(spec: RunSpec) -> RunSpec:
    """What a run computes: its spec without its key and without the settings its method
    does not read (a detector's and a reaction's unless PD, planning unless Dyna). Runs
    of one world with the same identity give the same records, so a sweep computes each
    identity once (a QL baseline crossed with detector parameters, for instance)."""
    s = replace(spec, key="")
    if s.method != "PD":
        s = replace(s, **{f: getattr(_BLANK, f) for f in DETECTOR_FIELDS + REACTION_FIELDS})
    if s.method not in ("DynaQ", "DynaQPlus"):
        s = replace(s, **{f: getattr(_BLANK, f) for f in PLANNING_FIELDS})
    elif s.method == "DynaQ":
        s = replace(s, kappa=_BLANK.kappa)
    return s


def same_runs(runs: Sequence[PreparedRun]) -> list[list[PreparedRun]]:
    """``runs`` grouped by world and :func:`identity`, in first-seen order."""
    groups: dict[tuple[str, RunSpec], list[PreparedRun]] = {}
    for r in runs:
        groups.setdefault((r.world_key, identity(r.spec)), []).append(r)
    return list(groups.values())


def execute(runs: Sequence[PreparedRun],
            on_result: Callable[[PreparedRun, RunResult], None],
            on_progress: Callable[[int, int, int], None] | None = None,
            n_slots: int = MAX_SLOTS) -> None:
    """Run ``runs`` in this process, packing runs that share a world into batches.

    Runs with the same world and :func:`identity` are computed once; each of them gets
    the result under its own spec (its key, its config hash and columns when written),
    and counts as a finished run for ``on_progress``.

    The compiled code is compiled (with a line on stderr) or loaded first, so no run's
    ``wall_time_s`` counts it (:mod:`dynrl_cli.experiment.warmup`).
    """
    if runs:
        warmup.ensure_compiled()
        warmup.warm_up()
    worlds: dict[str, list[list[PreparedRun]]] = {}
    for same in same_runs(runs):
        worlds.setdefault(same[0].world_key, []).append(same)
    for units in worlds.values():
        by_key = {u[0].key: u for u in units}
        eng = Engine(units[0][0].world, n_slots=max(1, min(n_slots, len(units))))
        for res in eng.run([u[0].spec for u in units], on_progress=on_progress):
            first, *others = by_key[res.spec.key]
            on_result(first, res)
            for r in others:
                on_result(r, replace(res, spec=r.spec, computed_as=first.key))
                if on_progress is not None:
                    on_progress(0, len(res.steps), 1)


def iter_results(runs: Sequence[PreparedRun], n_slots: int = MAX_SLOTS) -> Iterator[RunResult]:
    """Convenience for library users: run in memory and yield results in finish order."""
    out: list[RunResult] = []
    execute(runs, lambda _r, res: out.append(res), n_slots=n_slots)
    yield from out


def peak_rss_mb() -> float:
    """The peak resident memory of this process so far, in MB (Linux reports KB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def manifest_row(run: PreparedRun, res: RunResult) -> dict[str, Any]:
    peak_mb = peak_rss_mb()
    return {"key": run.key, "config_hash": run.config_hash, "seed": run.spec.seed,
            "wall_time_s": round(res.wall_time_s, 3), "steps": int(res.steps.sum()),
            "process_peak_rss_mb": round(peak_mb, 1),
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "version": __version__,
            **({"computed_as": res.computed_as} if res.computed_as else {})}

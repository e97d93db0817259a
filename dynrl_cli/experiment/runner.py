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

from dynrl_cli._version import __version__
from dynrl_cli.config import RunConfig, config_hash, resolve_layout_path
from dynrl_cli.experiment import arrays, store, warmup
from dynrl_cli.experiment.engine import Engine, RunResult, WorldSpec
from dynrl_cli.experiment.spec import RunSpec, identity, spec_for
from dynrl_cli.world.layout import Layout, LayoutError, load_layout
from dynrl_cli.world.physics import MAX_SLOTS
from dynrl_cli.world.validate import validate_layout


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
        return WorldSpec(self.layout, w.step_mm, w.agent_radius_mm)

    def runs(self) -> list[PreparedRun]:
        world = self.world()
        w = self.cfg.world
        wkey = hashlib.sha256(repr((self.layout_text, w.step_mm, w.agent_radius_mm)).encode()).hexdigest()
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


def result_table(res: RunResult, config_hash: str,
                 columns: Sequence[tuple[str, Any]] = ()) -> pa.Table:
    """The per-episode table of one run (see :data:`store.BASE_SCHEMA`), plus ``columns``
    (constant per run, e.g. the swept keys of a sweep)."""
    s = res.spec
    n = len(res.steps)
    data: dict[str, Any] = {
        "run_key": arrays.constant(s.key, n),
        "config_hash": arrays.constant(config_hash, n),
        "method": arrays.constant(s.method, n),
        "detector": arrays.constant(s.detector_name, n),
        "change_kind": arrays.constant(s.change.kind, n),
        "change_start": arrays.constant(int(s.change.start_episode), n),
        "change_duration": arrays.constant(int(s.change.duration_episodes), n),
        "seed": arrays.constant(int(s.seed), n),
        "episode": arrays.numeric(np.arange(n, dtype=np.int64)),
        "steps": arrays.numeric(res.steps.astype(np.int64)),
        "detections": arrays.numeric(res.detections.astype(np.int64)),
        "truncated": arrays.numeric(res.truncated.astype(bool)),
        "wall_end_x": arrays.numeric(res.wall_end_x.astype(np.float64)),
        "entropy": arrays.numeric(res.entropy.astype(np.float64)),
    }
    for name, value in columns:
        data[name] = arrays.constant(value, n)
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


def same_runs(runs: Sequence[PreparedRun]) -> list[list[PreparedRun]]:
    """``runs`` grouped by world and :func:`identity`, in first-seen order."""
    groups: dict[tuple[str, str], list[PreparedRun]] = {}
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
        needed = warmup.variants([r.spec for r in runs])
        warmup.ensure_compiled(full=needed)
        warmup.warm_up(full=needed)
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

"""``dynrl bench --whole-process`` and ``--cold-start``: what a user waits for, start to end.

:mod:`dynrl_cli.bench` times the engine against the reference loop inside one warm
process. A user meets the whole process instead: Python starting, imports, loading (or
compiling) the compiled code, the layout checks, writing the results. These figures time
``dynrl`` commands as child processes, wall clock and CPU (user + system) both, so a busy
machine shows as wall time well above CPU time.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from dynrl_cli.experiment.engine import WorldSpec
from dynrl_cli.experiment.spec import make_spec
from dynrl_cli.world.layout import DEFAULT_LAYOUT


@dataclass
class Timed:
    """One child process: wall seconds and CPU seconds (user + system)."""

    wall_s: float
    cpu_s: float


def timed(args: list[str], env: dict[str, str] | None = None) -> Timed:
    """Run ``python -m dynrl_cli.cli ARGS`` to the end; raise if it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", *args], env=env,
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"dynrl {' '.join(args)} failed: {proc.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Timed(wall, cpu)


def _config(folder: Path, seeds: int, episodes: int, start: int, duration: int) -> Path:
    cfg = {"name": "bench", "episodes": episodes, "seeds": list(range(seeds)),
           "agent": {"method": "PD"},
           "change": {"kind": "extend", "start_episode": start, "duration_episodes": duration},
           "world": {"layout": str(DEFAULT_LAYOUT)}}
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def whole_process(seeds: int = 31, episodes: int = 150, start: int = 50, duration: int = 20,
                  reference_runs: int | None = None) -> dict[str, Any]:
    """``dynrl run`` of ``seeds`` x ``episodes`` (PD, the wall extending from ``start``
    over ``duration`` episodes) as one whole process on a warm cache, against the
    straightforward loop (:func:`dynrl_cli.bench.reference_run`: one Pymunk space per
    run, the agent in plain Python) on the same runs.

    The reference runs in this process on the first ``reference_runs`` runs (default:
    all); its time is scaled to the engine's total steps (its cost is per step), and it
    is charged nothing for starting Python or writing results, so the ratio favours it.
    """
    from dynrl_cli.bench import reference_run
    from dynrl_cli.experiment.store import read_results
    from dynrl_cli.world.layout import load_layout

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        cfg = _config(d, seeds, episodes, start, duration)
        timed(["compile"])  # the cache warm: the figure is a warm start
        run = timed(["run", "--config", str(cfg), "--out", str(d / "out"), "-q"])
        table = read_results(d / "out", columns=["seed", "steps"])
        engine_steps = int(sum(table.column("steps").to_pylist()))
    world = WorldSpec(load_layout(DEFAULT_LAYOUT))
    n_ref = min(seeds, reference_runs or seeds)
    specs = [make_spec(f"ref-{s}", s, {"episodes": episodes, "agent.method": "PD",
                                       "change.start_episode": start,
                                       "change.duration_episodes": duration})
             for s in range(n_ref)]
    t0 = time.perf_counter()
    ref_steps = sum(int(reference_run(world, s).sum()) for s in specs)
    ref_s = time.perf_counter() - t0
    ref_est = ref_s / ref_steps * engine_steps
    return {"seeds": seeds, "episodes": episodes, "change_start": start,
            "change_duration": duration, "engine_steps": engine_steps,
            "run_wall_s": run.wall_s, "run_cpu_s": run.cpu_s,
            "reference_runs": n_ref, "reference_steps": ref_steps, "reference_s": ref_s,
            "reference_s_for_engine_steps": ref_est, "ratio": ref_est / run.wall_s}


def cold_start() -> dict[str, Any]:
    """Start-up figures, each a child process: the first ``dynrl compile`` on an empty
    cache (the cold compile), ``dynrl run`` of 5 episodes x 1 seed on a cold and on a
    warm cache, ``dynrl --version`` and ``dynrl --help``."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(d / "numba")}
        cfg = _config(d, 1, 5, 1500, 175)
        small = ["run", "--config", str(cfg), "-q", "--out"]
        cold_run = timed([*small, str(d / "cold")], env)
        env["NUMBA_CACHE_DIR"] = str(d / "numba2")
        cold_compile = timed(["compile"], env)
        warm_run = timed([*small, str(d / "warm")], env)
        version = timed(["--version"], env)
        helps = timed(["--help"], env)
    return {name: {"wall_s": t.wall_s, "cpu_s": t.cpu_s} for name, t in (
        ("first run, cold cache", cold_run), ("dynrl compile, cold cache", cold_compile),
        ("run, warm cache", warm_run), ("dynrl --version", version),
        ("dynrl --help", helps))}


def measure_process(whole: bool, cold: bool, reference_runs: int | None) -> dict[str, Any]:
    """``cold_start`` and ``whole_process``, each when asked, under those names."""
    out: dict[str, Any] = {}
    if cold:
        out["cold_start"] = cold_start()
    if whole:
        out["whole_process"] = whole_process(reference_runs=reference_runs)
    return out

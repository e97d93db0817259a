"""``experiment/parallel.py``: tasks on worker processes, and what a sweep does when one fails.

A worker that dies and a task that raises both stop the sweep with one ``error:`` line
saying that the finished runs are saved; the same command then finishes the sweep, and
its table is the one an undisturbed sweep writes.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest
from conftest import write_sweep

from dynrl_cli.api import sweep_to_dir
from dynrl_cli.experiment import parallel, store

DIED = ("error: a worker process died (out of memory, or killed); finished runs are saved, "
        "run the same command to resume")


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _workers(pid: int) -> list[int]:
    """The pool's worker processes of the sweep ``pid`` (not multiprocessing's resource tracker)."""
    out = []
    for c in _children(pid):
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            out.append(c)
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_worker_that_dies_is_reported_and_a_resume_finishes(ref: tuple[Path, Path, Any],
                                                              tmp_path: Path) -> None:
    sw, _, whole = ref  # the shared tiny sweep (12 runs) and its table, run in one process
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "dynrl_cli.cli", "sweep", "-c", str(sw), "-o", str(out), "-w", "2", "-q"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    try:
        deadline = time.monotonic() + 120
        while killed is None and time.monotonic() < deadline and proc.poll() is None:
            ws = _workers(proc.pid)
            if ws:
                killed = ws[0]
                os.kill(killed, signal.SIGKILL)  # as the OOM killer would
            time.sleep(0.02)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert killed is not None, "no worker process appeared"
    assert proc.returncode == 1, err
    assert err.strip().splitlines()[-1] == DIED, err
    assert "Traceback" not in err
    assert len(store.completed_keys(out)) < 12  # the sweep stopped short

    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert store.read_results(out).equals(whole)
    assert len(store.read_manifest(out)) == 12


@pytest.mark.slow
def test_a_task_that_raises_is_reported_and_a_resume_finishes(ref: tuple[Path, Path, Any],
                                                              tmp_path: Path) -> None:
    from dynrl_cli.api import load_sweep

    sw, _, whole = ref
    out = tmp_path / "out"
    # one run's snapshot file cannot be written (a folder stands where it goes): its task
    # raises in a worker process, not in the sweep's
    victim = load_sweep(sw).runs()[-1].key
    store.snapshot_path(out, victim).mkdir(parents=True)
    store.mark(out)  # a folder dynrl made, with the obstacle in it
    with pytest.raises(parallel.SweepError) as e:
        sweep_to_dir(sw, out=out, workers=2)
    assert str(e.value) == (f"cannot write {store.snapshot_path(out.resolve(), victim)}: "
                            "Is a directory"), str(e.value)
    assert victim not in store.completed_keys(out)
    # what finished is kept; the manifest lists exactly the finished runs
    assert sorted(r["key"] for r in store.read_manifest(out)) == sorted(store.completed_keys(out))

    store.snapshot_path(out, victim).rmdir()
    again = sweep_to_dir(sw, out=out, workers=2)
    assert again.runs_total == 12
    assert store.read_results(out).equals(whole)


def test_a_failed_task_is_one_line_naming_the_exception() -> None:
    f: Future[Any] = Future()
    f.set_exception(ZeroDivisionError("division by zero"))
    with pytest.raises(parallel.SweepError) as e:
        parallel._task_result(f)
    assert str(e.value) == ("a run task failed: ZeroDivisionError: division by zero; finished runs are "
                            "saved (use --workers 1 to see the full traceback)")


def test_a_full_disk_in_a_worker_is_the_same_one_line() -> None:
    f: Future[Any] = Future()
    f.set_exception(OSError(errno.ENOSPC, "No space left on device", "DIR/runs/k.parquet"))
    with pytest.raises(parallel.SweepError) as e:
        parallel._task_result(f)
    assert str(e.value) == ("no space left on the device while writing DIR/runs/k.parquet; finished "
                            "runs are saved: free some space and run the same command to resume")


def test_plan_tasks_keeps_identical_runs_together_and_covers_every_run(tmp_path: Path) -> None:
    from dynrl_cli.api import load_sweep

    # QL ignores the detector: its two theta_m points compute the same thing
    sw = write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"], "detector.theta_m": [0.01, 0.02]},
                     seeds=[0, 1, 2])
    runs = load_sweep(sw).runs()
    for workers in (1, 2, 3, 12):
        tasks = parallel.plan_tasks(runs, workers)
        keys = [r.key for t in tasks for r in t]
        assert sorted(keys) == sorted(r.key for r in runs)  # every run exactly once
        for t in tasks:
            for r in t:  # a run's twins (same world, same identity) are in its task
                twins = [o.key for o in runs if o.world_key == r.world_key
                         and parallel.runner.identity(o.spec) == parallel.runner.identity(r.spec)]
                assert set(twins) <= {x.key for x in t}
    assert len(parallel.plan_tasks(runs, 2)) == 2

"""``dynrl sweep``: grid expansion, equality with single runs, workers, kill and resume, Dask."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow as pa
import pytest
import yaml
from conftest import GRID, write_sweep
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.config import ConfigError
from dynrl_cli.experiment import parallel, store
from dynrl_cli.experiment.sweep import load_sweep

REPO = Path(__file__).resolve().parents[1]
PAPER_LAYOUT = REPO / "configs" / "layouts" / "paper.yaml"
DYNRL = Path(sys.executable).parent / "dynrl"
DATA_COLUMNS = [f.name for f in store.BASE_SCHEMA]

def invoke(*args: str | Path) -> Any:
    return CliRunner().invoke(app, [str(a) for a in args])


def sweep_ok(*args: str | Path) -> Any:
    res = invoke("sweep", "--quiet", *args)
    assert res.exit_code == 0, res.output
    return res


# ---------------------------------------------------------------------------------------
# The sweep file


def test_cross_product_seeds_and_set(tmp_path: Path) -> None:
    sw = write_sweep(tmp_path, set={"max_steps": 1500})
    s = load_sweep(sw)
    assert s.name == "tiny"
    assert [p.values for p in s.points] == [
        (("agent.method", m), ("change.start_episode", c)) for m in ("QL", "PD") for c in (1, 3)]
    runs = s.runs()
    assert len(runs) == 4 * 3 and len({r.key for r in runs}) == 12
    assert [r.spec.seed for r in runs[:3]] == [0, 1, 2]
    assert {(r.spec.method, r.spec.change.start_episode) for r in runs} == {
        ("QL", 1), ("QL", 3), ("PD", 1), ("PD", 3)}
    assert all(r.spec.max_steps == 1500 and r.spec.episodes == 6 for r in runs)
    assert all(dict(r.columns) == {"agent.method": r.spec.method,
                                   "change.start_episode": r.spec.change.start_episode} for r in runs)

    s2 = load_sweep(sw, ["episodes=3", "seeds=[7, 8]", "agent.tau=0.2"])
    assert len(s2.runs()) == 4 * 2
    assert all(r.spec.episodes == 3 and r.spec.agent.tau == 0.2 for r in s2.runs())
    assert {r.spec.seed for r in s2.runs()} == {7, 8}
    assert s2.hash != s.hash

    with pytest.raises(ConfigError, match=r"--set change\.start_episode: .*grid"):
        load_sweep(sw, ["change.start_episode=5"])
    with pytest.raises(ConfigError, match=r"--set change: .*change\.start_episode"):
        load_sweep(sw, ["change={kind: none}"])


def test_nested_grid_means_dotted_keys_and_seeds_default_to_base(tmp_path: Path) -> None:
    nested = load_sweep(write_sweep(tmp_path / "a", grid={"agent": {"method": ["QL", "PD"]}}, seeds=None))
    dotted = load_sweep(write_sweep(tmp_path / "b", grid={"agent.method": ["QL", "PD"]}, seeds=None))
    assert [r.key for r in nested.runs()] == [r.key for r in dotted.runs()]
    assert [r.spec.seed for r in nested.runs()] == [0, 1, 0, 1]  # the base's seeds


def test_shipped_sweeps_load() -> None:
    paper = load_sweep(REPO / "configs" / "paper.yaml")
    assert paper.keys == ("agent.method", "change.start_episode") and len(paper.runs()) == 120
    assert {r.spec.episodes for r in paper.runs()} == {5000}
    assert {(r.spec.method, r.spec.change.start_episode) for r in paper.runs()} == {
        (m, c) for m in ("QL", "PD") for c in (50, 500, 1500)}
    sens = load_sweep(REPO / "configs" / "sweeps" / "sensitivity.yaml")
    assert len(sens.points) == 9 and {r.spec.method for r in sens.runs()} == {"PD"}
    assert {(r.spec.detector.theta_m, r.spec.detector.theta_t) for r in sens.runs()} == {
        (m, t) for m in (0.005, 0.01, 0.02) for t in (3, 5, 8)}
    none = load_sweep(REPO / "configs" / "sweeps" / "no_change.yaml")
    assert {(r.spec.method, r.spec.change.kind) for r in none.runs()} == {("QL", "none"), ("PD", "none")}


BAD = {
    "unknown grid key": ({"grid": {"agent.taux": [1]}}, [], r"tiny\.yaml: grid\.agent\.taux: unknown key"),
    "bad value": ({"grid": {"agent.tau": [0.1, -1]}}, [],
                  r"tiny\.yaml: grid\.agent\.tau\[1\]: .*greater than 0 \(got -1\)"),
    "not a list": ({"grid": {"agent.tau": 0.1}}, [], r"grid\.agent\.tau: needs a list"),
    "section": ({"grid": {"agent": [{"tau": 0.1}]}}, [], r"grid\.agent: is a section"),
    "seeds in grid": ({"grid": {"seeds": [[0], [1]]}}, [], r"grid\.seeds: seeds are not a grid key"),
    "bad combination": ({"grid": {"detector.ema_short": [10, 20], "detector.ema_long": [15, 30]}}, [],
                        r"grid point \(detector\.ema_short=20, detector\.ema_long=15\): detector: "
                        r"ema_short \(20\) must be smaller"),
    "repeated value": ({"grid": {"agent.tau": [0.1, 0.1]}}, [], r"same experiment"),
    "missing base": ({"base": "missing.yaml"}, [], r"tiny\.yaml: base: file not found: .*missing\.yaml"),
    "unknown top key": ({"gird": {}}, [], r"tiny\.yaml: gird: unknown key"),
    "set and grid": ({"set": {"agent.method": "QL"}}, [],
                     r"set\.agent\.method: agent\.method is also in the grid"),
    "--set grid key": ({}, ["--set", "agent.method=QL"], r"--set agent\.method: .*grid"),
    "--set bad value": ({}, ["--set", "episodes=0"],
                        r"^error: --set episodes: Input should be greater than or equal to 1 \(got 0\)$"),
}


@pytest.mark.parametrize(("sweep", "extra", "message"), list(BAD.values()), ids=list(BAD))
def test_bad_sweep_is_one_line_exit_1_and_writes_nothing(
        tmp_path: Path, sweep: dict[str, Any], extra: list[str], message: str) -> None:
    sw = write_sweep(tmp_path, **sweep)
    out = tmp_path / "out"
    res = invoke("sweep", "--config", sw, "--out", out, "--quiet", *extra)
    assert res.exit_code == 1
    assert "Traceback" not in res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert re.search(message, lines[0]), lines[0]
    assert not out.exists()


def test_missing_sweep_file(tmp_path: Path) -> None:
    res = invoke("sweep", "--config", tmp_path / "nope.yaml", "--out", tmp_path / "out")
    assert res.exit_code == 1 and "sweep file not found" in res.stderr and "nope.yaml" in res.stderr
    assert not (tmp_path / "out").exists()


def test_help_has_an_example() -> None:
    res = invoke("sweep", "--help")
    assert res.exit_code == 0
    assert "dynrl sweep paper --workers 8" in res.output


# ---------------------------------------------------------------------------------------
# Results


def test_sweep_table_equals_single_runs(ref: tuple[Path, Path, pa.Table], tmp_path: Path) -> None:
    sw, out, table = ref
    assert table.num_rows == 12 * 6
    assert table.column("agent.method").to_pylist() == table.column("method").to_pylist()
    assert table.column("change.start_episode").to_pylist() == table.column("change_start").to_pylist()
    base = sw.parent / "base.yaml"
    for method in ("QL", "PD"):
        for start in (1, 3):
            d = tmp_path / f"{method}{start}"
            res = invoke("run", "--config", base, "--out", d, "--quiet", "--set", "seeds=[0,1,2]",
                         "--set", f"agent.method={method}", "--set", f"change.start_episode={start}")
            assert res.exit_code == 0, res.output
            single = store.read_results(d).select(DATA_COLUMNS)
            mask = [m == method and c == start for m, c in zip(
                table.column("method").to_pylist(), table.column("change_start").to_pylist(), strict=True)]
            part = table.filter(pa.array(mask)).select(DATA_COLUMNS)
            assert part.num_rows == 3 * 6
            assert part.equals(single), (method, start)


def test_config_and_manifest(ref: tuple[Path, Path, pa.Table]) -> None:
    sw, out, table = ref
    saved = store.read_config(out)
    assert saved is not None
    assert saved["sweep"]["contents"] == yaml.safe_load(sw.read_text())
    assert saved["base"]["episodes"] == 6 and saved["base"]["seeds"] == [0, 1, 2]
    assert saved["grid"] == GRID and "dynrl_version" in saved
    rows = store.read_manifest(out)
    keys = set(table.column("run_key").to_pylist())
    assert {r["key"] for r in rows} == keys and len(rows) == len(keys)
    by_key = {r["key"]: r for r in rows}
    steps = {k: 0 for k in keys}
    for k, s in zip(table.column("run_key").to_pylist(), table.column("steps").to_pylist(), strict=True):
        steps[k] += s
    for k, r in by_key.items():
        assert r["steps"] == steps[k] and r["config_hash"] == k.split("-s")[0]
        assert r["seed"] == int(k.split("-s")[1]) and r["version"] and r["wall_time_s"] >= 0


def test_manifest_lists_only_complete_runs_and_reader_skips_a_torn_line(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "abc-s0.json").write_text(json.dumps({"key": "abc-s0"}))  # no parquet
    assert store.rebuild_manifest(tmp_path) == 0
    (tmp_path / store.MANIFEST).write_text('{"key": "a-s0"}\n{"key": "a-s1"}\n{"key": "a-')
    assert [r["key"] for r in store.read_manifest(tmp_path)] == ["a-s0", "a-s1"]


def test_resume_skips_completed_runs(ref: tuple[Path, Path, pa.Table], tmp_path: Path) -> None:
    sw, out, table = ref
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    mtimes = {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()}
    (copy / "runs" / ".stale.parquet.x.tmp").write_text("junk from a killed writer")
    res = sweep_ok("--config", sw, "--out", copy)
    assert "12 of 12 runs already in" in res.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()} == mtimes
    assert store.read_results(copy).equals(table)


def test_changed_config_is_refused_unless_force(ref: tuple[Path, Path, pa.Table], tmp_path: Path) -> None:
    sw, out, _ = ref
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    before = sorted(p.name for p in (copy / "runs").iterdir())
    res = invoke("sweep", "--config", sw, "--out", copy, "--quiet", "--set", "episodes=4")
    assert res.exit_code == 1 and "different config" in res.stderr and "Traceback" not in res.output
    assert sorted(p.name for p in (copy / "runs").iterdir()) == before
    sweep_ok("--config", sw, "--out", copy, "--set", "episodes=4", "--force", "--workers", "1")
    new = store.read_results(copy)
    assert new.num_rows == 12 * 4 and set(new.column("episode").to_pylist()) == {0, 1, 2, 3}
    assert len(store.read_manifest(copy)) == 12
    saved = store.read_config(copy)
    assert saved is not None and saved["base"]["episodes"] == 4


def test_workers_2_equals_workers_1(ref: tuple[Path, Path, pa.Table], tmp_path: Path) -> None:
    sw, _, table = ref
    sweep_ok("--config", sw, "--out", tmp_path / "w2", "--workers", "2")
    assert store.read_results(tmp_path / "w2").equals(table)


# ---------------------------------------------------------------------------------------
# Task planning


def test_plan_tasks_packs_full_batches_of_one_world() -> None:
    runs = load_sweep(REPO / "configs" / "paper.yaml").runs()
    for workers, n_tasks, size in ((1, 4, 30), (2, 4, 30), (16, 15, 8), (500, 120, 1)):
        tasks = parallel.plan_tasks(runs, workers)
        assert len(tasks) == n_tasks and max(len(t) for t in tasks) == size
        assert sorted(r.key for t in tasks for r in t) == sorted(r.key for r in runs)
        assert max(len(t) for t in tasks) <= 31


def test_plan_tasks_never_mixes_worlds(tmp_path: Path) -> None:
    s = load_sweep(write_sweep(tmp_path, grid={"world.step_mm": [20.0, 25.0], "agent.method": ["QL", "PD"]},
                               seeds=list(range(20))))
    tasks = parallel.plan_tasks(s.runs(), 1)
    assert len({r.world_key for r in s.runs()}) == 2
    assert all(len({r.world_key for r in t}) == 1 for t in tasks)
    assert sorted(len(t) for t in tasks) == [20, 20, 20, 20]  # 40 runs per world, <= 31 a task


# ---------------------------------------------------------------------------------------
# Kill and resume


def test_killed_sweep_resumes_to_the_same_table(tmp_path: Path) -> None:
    if not DYNRL.is_file():
        pytest.skip("dynrl console script not installed in this environment")
    # Short and long runs in every task: the short ones are written long before the end.
    sw = write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"], "episodes": [2, 30]},
                     seeds=[0, 1, 2, 3])
    n = 16
    out = tmp_path / "killed"
    cmd = [str(DYNRL), "sweep", "--config", str(sw), "--out", str(out), "--workers", "2", "--quiet"]
    log = tmp_path / "killed.log"
    with log.open("w") as fh:
        proc = subprocess.Popen(cmd, start_new_session=True, stdout=fh, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if store.completed_keys(out):
                break
            time.sleep(0.01)
        done_at_kill = store.completed_keys(out)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert 1 <= len(done_at_kill) < n, (len(done_at_kill), log.read_text())
    partial = store.read_results(out)  # only complete runs, never a temporary file
    assert set(partial.column("run_key").to_pylist()) <= store.completed_keys(out)

    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert "runs already in" in again.stderr
    resumed = store.read_results(out)

    whole = tmp_path / "whole"
    sweep_ok("--config", sw, "--out", whole, "--workers", "1")
    assert resumed.equals(store.read_results(whole))
    assert resumed.num_rows == 8 * 2 + 8 * 30
    assert not [p for p in out.rglob(".*.tmp")]
    assert sorted(r["key"] for r in store.read_manifest(out)) == sorted(store.completed_keys(out))


# ---------------------------------------------------------------------------------------
# Dask


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_dask_cluster_gives_the_same_table(ref: tuple[Path, Path, pa.Table], tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    sw, _, table = ref
    out = tmp_path / "dask"
    with distributed.LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        sweep_ok("--config", sw, "--out", out, "--scheduler", cluster.scheduler_address)
    assert store.read_results(out).equals(table)
    assert len(store.read_manifest(out)) == 12


def test_dask_missing_is_a_clear_error(ref: tuple[Path, Path, pa.Table], tmp_path: Path,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if not installed
    res = invoke("sweep", "--config", ref[0], "--out", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:1")
    assert res.exit_code == 1 and "needs Dask" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_is_a_clear_error(ref: tuple[Path, Path, pa.Table], tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 0.5)
    addr = f"tcp://127.0.0.1:{_free_port()}"
    res = invoke("sweep", "--config", ref[0], "--out", tmp_path / "o", "--scheduler", addr)
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.stderr.startswith(f"error: cannot reach the Dask scheduler at {addr}")
    assert not (tmp_path / "o").exists()


def test_variants_cross_the_grid_and_name_a_column(tmp_path: Path) -> None:
    p = write_sweep(tmp_path, grid={"change.start_episode": [1, 3]}, seeds=[0],
                    variants={"none": {"agent.method": "QL"},
                              "oracle": {"agent.method": "PD", "detector.kind": "oracle"}})
    sw = load_sweep(p)
    assert [p.label() for p in sw.points] == [
        "variant=none, change.start_episode=1", "variant=none, change.start_episode=3",
        "variant=oracle, change.start_episode=1", "variant=oracle, change.start_episode=3"]
    out = tmp_path / "out"
    sweep_ok("--config", p, "--out", out, "--workers", "1")
    import pandas as pd

    df = pd.read_parquet(out / "runs")
    assert sorted(df.variant.unique()) == ["none", "oracle"]
    assert set(df[df.variant == "none"].method) == {"QL"}
    assert df.groupby("variant").change_start.nunique().tolist() == [2, 2]


def test_variant_key_clashing_with_the_grid_is_refused(tmp_path: Path) -> None:
    p = write_sweep(tmp_path, variants={"a": {"agent.method": "QL"}})
    with pytest.raises(ConfigError, match="variants.a.agent.method"):
        load_sweep(p)
    p = write_sweep(tmp_path, grid={"change.start_episode": [1]}, variants={"a": {"agent.colour": 1}})
    with pytest.raises(ConfigError, match="unknown key"):
        load_sweep(p)


def test_identical_runs_are_computed_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # QL crossed with a detector setting: the QL runs of both settings compute the same
    # thing. Each is computed once, written under both keys, and equal to a single run.
    from dynrl_cli.experiment import runner

    sw = write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"], "detector.theta_m": [0.005, 0.02]},
                     seeds=[0, 1])
    runs = load_sweep(sw).runs()
    assert len(runs) == 8 and len(runner.same_runs(runs)) == 6
    for workers in (1, 2, 4):  # the two copies always land in one task
        for t in parallel.plan_tasks(runs, workers):
            for r in runs:
                twins = {o.key for o in runs if runner.identity(o.spec) == runner.identity(r.spec)}
                assert twins <= {o.key for o in t} or not twins & {o.key for o in t}
    computed: list[str] = []
    real_run = runner.Engine.run
    keys = {r.key for r in runs}

    def counting_run(self: Any, specs: Any, **kw: Any) -> Any:
        specs = list(specs)
        computed.extend(s.key for s in specs if s.key in keys)  # not the compile's warm-up run
        return real_run(self, specs, **kw)

    monkeypatch.setattr(runner.Engine, "run", counting_run)
    out = tmp_path / "out"
    res = sweep_ok("--config", sw, "--out", out, "--workers", "1")
    assert "2 runs compute exactly what another run" in res.output
    assert len(computed) == 6
    table = store.read_results(out)
    assert len(store.completed_keys(out)) == 8 and table.num_rows == 8 * 6
    ql = table.filter(pa.compute.equal(table.column("method"), "QL"))
    low = ql.filter(pa.compute.equal(ql.column("detector.theta_m"), 0.005)).select(DATA_COLUMNS)
    high = ql.filter(pa.compute.equal(ql.column("detector.theta_m"), 0.02)).select(DATA_COLUMNS)
    record = [c for c in DATA_COLUMNS if c not in ("run_key", "config_hash")]
    assert low.select(record).equals(high.select(record))
    assert low.column("run_key").to_pylist() != high.column("run_key").to_pylist()
    single = tmp_path / "single"
    r = invoke("run", "--config", sw.parent / "base.yaml", "--out", single, "--quiet",
               "--set", "seeds=[0,1]", "--set", "agent.method=QL", "--set", "detector.theta_m=0.02")
    assert r.exit_code == 0, r.output
    assert store.read_results(single).select(DATA_COLUMNS).equals(high)
    rows = store.read_manifest(out)
    assert len(rows) == 8
    copies = [r for r in rows if "computed_as" in r]
    assert len(copies) == 2  # each names the run that computed it, one of the QL runs
    keys = {r["key"]: r for r in rows}
    for c in copies:
        orig = keys[c["computed_as"]]
        assert "computed_as" not in orig and orig["seed"] == c["seed"] and orig["steps"] == c["steps"]

"""``experiment/runner.py``: a config becomes runs with stable keys; executing them writes
what the store reads back; runs that compute the same thing are computed once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_LAYOUT

from dynrl_cli.config import RunConfig
from dynrl_cli.experiment import runner, store
from dynrl_cli.world.layout import LayoutError


def _cfg(**kw: object) -> RunConfig:
    d: dict = {"name": "t", "episodes": 3, "seeds": [0, 1], "max_steps": 400,
               "change": {"start_episode": 1, "duration_episodes": 1},
               "world": {"layout": str(PAPER_LAYOUT)}}
    d.update(kw)
    return RunConfig.model_validate(d)


def test_runs_are_keyed_by_config_hash_and_seed(tmp_path: Path) -> None:
    prep = runner.prepare(_cfg(), tmp_path)
    runs = prep.runs()
    assert [r.key for r in runs] == [f"{prep.hash}-s0", f"{prep.hash}-s1"]
    assert len(prep.hash) == 12 and all(r.config_hash == prep.hash for r in runs)
    # the same config from another folder is the same computation: the same keys
    assert [r.key for r in runner.prepare(_cfg(), tmp_path / "elsewhere").runs()] == [r.key for r in runs]
    # a changed parameter is another computation
    other = runner.prepare(_cfg(agent={"tau": 0.2}), tmp_path)
    assert other.hash != prep.hash
    # the saved config names the layout file by an absolute path
    assert Path(prep.resolved()["world"]["layout"]).resolve() == PAPER_LAYOUT.resolve()
    assert store.CONFIG_METADATA_KEY in runs[0].metadata()


def test_a_missing_layout_is_a_layout_error(tmp_path: Path) -> None:
    with pytest.raises(LayoutError) as e:
        runner.prepare(_cfg(world={"layout": str(tmp_path / "nope.yaml")}), tmp_path)
    assert "nope.yaml" in str(e.value)


def test_execute_computes_identical_runs_once_and_writes_each(tmp_path: Path) -> None:
    # QL ignores the detector: these two configs are one computation under two keys
    a = runner.prepare(_cfg(agent={"method": "QL"}, seeds=[3]), tmp_path)
    b = runner.prepare(_cfg(agent={"method": "QL"}, seeds=[3], detector={"theta_m": 0.5}), tmp_path)
    runs = a.runs() + b.runs()
    assert runs[0].key != runs[1].key
    assert len(runner.same_runs(runs)) == 1
    got: dict[str, runner.RunResult] = {}
    progress: list[tuple[int, int, int]] = []

    def on_result(r: runner.PreparedRun, res: runner.RunResult) -> None:
        got[r.key] = res
        runner.write_result(tmp_path, res, r.config_hash, r.columns, r.metadata())

    runner.execute(runs, on_result, on_progress=lambda *p: progress.append(p))
    assert set(got) == {runs[0].key, runs[1].key}
    first, second = got[runs[0].key], got[runs[1].key]
    assert np.array_equal(first.steps, second.steps)
    assert second.computed_as == runs[0].key and not first.computed_as
    assert sum(p[2] for p in progress) == 2  # both count as finished runs
    assert sum(p[1] for p in progress) == 6  # 3 episodes each
    table = store.read_results(tmp_path)
    assert sorted(set(table.column("run_key").to_pylist())) == sorted(got)
    assert table.num_rows == 6
    assert store.snapshot_path(tmp_path, runs[1].key).is_file()
    row = runner.manifest_row(runs[1], second)
    assert row["key"] == runs[1].key and row["steps"] == int(second.steps.sum())
    assert row["computed_as"] == runs[0].key
    assert row["process_peak_rss_mb"] > 0


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs Linux /proc")
def test_peak_rss_is_this_processes_high_water_mark_in_megabytes() -> None:
    hwm_kb = next(int(line.split()[1]) for line in Path("/proc/self/status").read_text().splitlines()
                  if line.startswith("VmHWM:"))
    assert abs(runner.peak_rss_mb() - hwm_kb / 1024.0) < 8.0

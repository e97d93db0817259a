"""One lock for every writer of a results folder: ``run`` and ``sweep`` hold it while they
write, and ``--force`` never deletes what another command is writing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from test_sweep import write_sweep
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.experiment import lock, runner, store

cli = CliRunner()


def invoke(*args: str | Path) -> Any:
    return cli.invoke(app, [str(a) for a in args])


def test_force_never_deletes_a_folder_another_command_writes(tiny_config: Path, tmp_path: Path) -> None:
    sw = write_sweep(tmp_path / "sw", grid={"agent.method": ["QL", "PD"]}, seeds=[0])
    out = tmp_path / "out"
    assert invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1").exit_code == 0
    before = sorted(p.name for p in (out / "runs").iterdir())
    with lock.results_lock(out):  # as a sweep still running on it would
        for cmd in (("run", "-c", tiny_config, "-o", out, "-q", "--force"),
                    ("sweep", "-c", sw, "-o", out, "-q", "--force", "--set", "episodes=7")):
            res = invoke(*cmd)
            assert res.exit_code == 1, res.output
            assert res.output.strip() == (f"error: another dynrl command is writing to {out.resolve()}; "
                                          "wait for it to finish or use another --out") or \
                res.output.strip() == (f"error: another dynrl command is writing to {out}; "
                                       "wait for it to finish or use another --out"), res.output
            assert sorted(p.name for p in (out / "runs").iterdir()) == before
    # once the lock is free, --force replaces them
    res = invoke("run", "-c", tiny_config, "-o", out, "-q", "--force")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (out / "runs").iterdir()) != before


def _record_lock_at_each_write(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Whether the results folder is locked at each run written (filled as runs are written)."""
    seen: list[bool] = []
    real = runner.write_result

    def write(o: Path, *a: Any, **k: Any) -> None:
        seen.append(lock.is_locked(o))
        real(o, *a, **k)

    monkeypatch.setattr(runner, "write_result", write)
    return seen


def test_run_holds_the_lock_while_it_writes(tiny_config: Path, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "o"
    seen = _record_lock_at_each_write(monkeypatch)
    res = invoke("run", "-c", tiny_config, "-o", out, "-q")
    assert res.exit_code == 0, res.output
    assert seen == [True, True]
    assert not lock.is_locked(out)  # released at the end
    assert len(store.completed_keys(out)) == 2


def test_sweep_holds_the_lock_while_it_writes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sw = write_sweep(tmp_path / "sw", grid={"agent.method": ["QL", "PD"]}, seeds=[0])
    out = tmp_path / "out"
    seen = _record_lock_at_each_write(monkeypatch)
    res = invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1")
    assert res.exit_code == 0, res.output
    assert seen == [True, True]
    assert not lock.is_locked(out)
    assert len(store.completed_keys(out)) == 2


def test_the_opener_holds_the_lock_and_sorts_damaged_runs(tmp_path: Path) -> None:
    """store.open_results, the one opener of run and sweep: locked inside, config written,
    a damaged run file deleted and reported; another config refused before anything."""
    out = tmp_path / "o"
    saved = {"dynrl_version": "x", "config_hash": "h", "config": {"a": 1}}
    with store.open_results(out, saved, False, {"k-s0": 3}) as opened:
        assert lock.is_locked(out)
        assert store.read_config(out) == saved
        assert opened.done == set() and opened.damaged == {}
        store.run_path(out, "k-s0").parent.mkdir(parents=True, exist_ok=True)
        store.run_path(out, "k-s0").write_bytes(b"")
    assert not lock.is_locked(out)
    with store.open_results(out, saved, False, {"k-s0": 3}) as opened:
        assert opened.damaged == {"k-s0": "empty file"}
        assert not store.run_path(out, "k-s0").exists()
    other = {**saved, "config": {"a": 2}}
    with pytest.raises(store.ResultsDirError), store.open_results(out, other, False, {}):
        pass
    assert store.read_config(out) == saved  # nothing written
    with store.open_results(out, other, True, {}):  # --force: the other config replaces it
        pass
    assert store.read_config(out) == other

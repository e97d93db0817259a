"""Results on disk under faults: damaged run files are recomputed (and said so), a damaged
config.yaml, a full disk and an unwritable folder each end in one error line, and what
is written reads back whole."""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pytest
import yaml
from test_sweep import DATA_COLUMNS, write_sweep
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.experiment import store

runner = CliRunner()


def invoke(*args: str | Path) -> Any:
    return runner.invoke(app, [str(a) for a in args])


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "empty":
        path.write_bytes(b"")
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbage":
        path.write_bytes(b"PAR1" + os.urandom(len(data) - 8) + b"PAR1")
    elif how == "short":  # a valid Parquet file with too few episodes
        import pyarrow.parquet as pq

        t = pq.read_table(path)
        pq.write_table(t.slice(0, t.num_rows - 1), path)


def _errors_only(output: str) -> list[str]:
    return [ln for ln in output.strip().splitlines() if ln.startswith("error:")]


@pytest.fixture(scope="module")
def done_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, pa.Table]:
    """A finished tiny `dynrl run`: (config, out, table)."""
    from conftest import PAPER_LAYOUT

    folder = tmp_path_factory.mktemp("run")
    cfg = folder / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "tiny", "episodes": 5, "seeds": [0, 1, 2], "max_steps": 2000,
        "change": {"start_episode": 2, "duration_episodes": 2},
        "world": {"layout": str(PAPER_LAYOUT)}}))
    out = folder / "out"
    res = invoke("run", "-c", cfg, "-o", out, "-q")
    assert res.exit_code == 0, res.output
    return cfg, out, store.read_results(out)


@pytest.mark.parametrize("how", ["empty", "truncated", "garbage", "short"])
def test_run_recomputes_a_damaged_run_file(done_run: tuple[Path, Path, pa.Table], how: str,
                                           tmp_path: Path) -> None:
    import shutil

    cfg, ref_out, table = done_run
    out = tmp_path / "o"
    shutil.copytree(ref_out, out)
    victim = sorted((out / "runs").glob("*.parquet"))[1]
    _damage(victim, how)
    # findings and plot on the damaged folder: one error line, no traceback
    if how != "short":
        for cmd in (("findings", out), ("plot", out, "-o", tmp_path / "figs")):
            res = invoke(*cmd)
            assert res.exit_code == 1 and "Traceback" not in res.output, res.output
            assert "cannot read the results in" in res.output and victim.name in res.output, res.output
    res = invoke("run", "-c", cfg, "-o", out, "-q")
    assert res.exit_code == 0, res.output
    assert f"note: {victim} was damaged" in res.output and "it is recomputed" in res.output
    assert "2 of 3 runs already in" in res.output
    assert store.read_results(out).equals(table)


def test_sweep_recomputes_a_run_that_disagrees_with_its_manifest_row(tmp_path: Path) -> None:
    sw = write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"]}, seeds=[0, 1])
    out = tmp_path / "out"
    assert invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1").exit_code == 0
    table = store.read_results(out)
    keys = sorted(store.completed_keys(out))
    row = out / store.MANIFEST_ROWS / f"{keys[0]}.json"
    row.write_text(row.read_text().replace('"steps": ', '"steps": 1'))  # a different total
    _damage(store.run_path(out, keys[1]), "truncated")
    res = invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1")
    assert res.exit_code == 0, res.output
    assert res.output.count("was damaged") == 2 and "its manifest row says" in res.output
    assert store.read_results(out).equals(table)
    assert len(store.read_manifest(out)) == 4


def test_a_damaged_config_yaml_in_the_results_folder(done_run: tuple[Path, Path, pa.Table],
                                                     tmp_path: Path) -> None:
    import shutil

    cfg, ref_out, table = done_run
    for text in ("a: [1\n", "- just\n- a list\n", "\0\1\2"):
        out = tmp_path / f"o{len(text)}"
        shutil.copytree(ref_out, out)
        (out / "config.yaml").write_text(text)
        res = invoke("run", "-c", cfg, "-o", out, "-q")
        assert res.exit_code == 1 and "Traceback" not in res.output, res.output
        assert "damaged" in res.output and "--force" in res.output
        assert len(_errors_only(res.output)) == 1
        res = invoke("run", "-c", cfg, "-o", out, "-q", "--force")
        assert res.exit_code == 0, res.output
        assert store.read_results(out).equals(table)


def _full_disk_after(monkeypatch: pytest.MonkeyPatch, n_ok: int) -> None:
    """Parquet writes fail with ENOSPC after ``n_ok`` succeed (as a full disk does)."""
    import pyarrow.parquet as pq

    real = pq.write_table
    calls = {"n": 0}

    def write(table: pa.Table, where: Any, *a: Any, **k: Any) -> None:
        calls["n"] += 1
        if calls["n"] > n_ok:
            with open(where, "wb") as fh:
                fh.write(b"PAR1 half")  # a partly written temporary file
            raise OSError(errno.ENOSPC, "No space left on device", str(where))
        real(table, where, *a, **k)

    monkeypatch.setattr(store.pq, "write_table", write)


def test_a_full_disk_under_run_is_one_error_line_and_resumes(
        done_run: tuple[Path, Path, pa.Table], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg, _, table = done_run
    out = tmp_path / "o"
    with monkeypatch.context() as m:
        _full_disk_after(m, 1)
        res = invoke("run", "-c", cfg, "-o", out, "-q")
    assert res.exit_code == 1, res.output
    errs = _errors_only(res.output)
    assert len(errs) == 1 and "no space left on the device while writing" in errs[0], res.output
    assert "Traceback" not in res.output
    assert len(store.completed_keys(out)) == 1 and not list(out.rglob(".*.tmp"))
    res = invoke("run", "-c", cfg, "-o", out, "-q")
    assert res.exit_code == 0 and store.read_results(out).equals(table)


def test_a_full_disk_under_sweep_workers_1(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sw = write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"]}, seeds=[0, 1])
    out, whole = tmp_path / "out", tmp_path / "whole"
    with monkeypatch.context() as m:
        _full_disk_after(m, 2)
        res = invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1")
    assert res.exit_code == 1, res.output
    errs = _errors_only(res.output)
    assert len(errs) == 1 and "no space left on the device" in errs[0] and "resume" in errs[0]
    assert not list(out.rglob(".*.tmp"))
    assert invoke("sweep", "-c", sw, "-o", out, "-q", "-w", "1").exit_code == 0
    assert invoke("sweep", "-c", sw, "-o", whole, "-q", "-w", "1").exit_code == 0
    assert store.read_results(out).select(DATA_COLUMNS).equals(store.read_results(whole).select(DATA_COLUMNS))


def test_an_unwritable_out_is_one_error_line(done_run: tuple[Path, Path, pa.Table], tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    cfg, _, _ = done_run
    sw = write_sweep(tmp_path / "sw", grid={"agent.method": ["QL", "PD"]}, seeds=[0])
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        targets = [ro / "out"]
    else:  # root writes anywhere a mode allows; /sys refuses even root
        targets = [Path("/sys/dynrl-test-out")] if Path("/sys").is_dir() else []
    for target in targets:
        for cmd in (("run", "-c", cfg, "-o", target, "-q"), ("sweep", "-c", sw, "-o", target, "-q")):
            res = invoke(*cmd)
            assert res.exit_code == 1 and "Traceback" not in res.output, res.output
            errs = _errors_only(res.output)
            assert len(errs) == 1 and "cannot create" in errs[0], res.output
    # a folder that exists but whose files cannot be written (simulated, as root ignores modes)
    out = tmp_path / "o"
    real = store.tempfile.mkstemp

    def refuse(*a: Any, **k: Any) -> Any:
        raise PermissionError(errno.EACCES, "Permission denied", str(k.get("dir", "?")))

    monkeypatch.setattr(store.tempfile, "mkstemp", refuse)
    res = invoke("run", "-c", cfg, "-o", out, "-q")
    monkeypatch.setattr(store.tempfile, "mkstemp", real)
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert _errors_only(res.output) == [f"error: cannot write {out}: Permission denied (check the "
                                        "folder's permissions, or use another --out)"], res.output


def test_plot_into_a_read_only_folder(done_run: tuple[Path, Path, pa.Table], tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    _, out, _ = done_run
    figs = tmp_path / "figs"
    figs.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == figs and mode & os.W_OK else real(p, mode))
    res = invoke("plot", out, "-o", figs)
    assert res.exit_code == 1
    assert res.output.strip() == f"error: cannot write in {figs}: permission denied (give another --out)"
    assert not list(figs.iterdir())

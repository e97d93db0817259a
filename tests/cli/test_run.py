"""`dynrl run` through Typer's CliRunner: the table it writes and every bad-input case."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import CORRIDOR
from typer.testing import CliRunner

from dynrl_cli.cli import app

runner = CliRunner()
COLUMNS = {"change_start": "int64", "seed": "int64", "episode": "int64", "steps": "int64",
           "detections": "int64", "truncated": "bool", "wall_end_x": "float64"}


def test_run_writes_config_and_table(tiny_config: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", "--config", str(tiny_config), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["dynrl_version"] and saved["config"]["episodes"] == 12
    df = pd.read_parquet(out / "runs")
    for col, kind in COLUMNS.items():
        assert str(df[col].dtype) == kind, col
    assert df.method.map(type).eq(str).all()
    assert len(df) == 2 * 12
    assert sorted(df.seed.unique()) == [0, 1]
    assert df.groupby("seed").episode.apply(list).map(lambda e: e == list(range(12))).all()
    assert (df.method == "PD").all() and (df.change_start == 4).all()
    assert "mean steps per episode" in res.output
    # the same command again finds everything done and changes nothing
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    res2 = runner.invoke(app, ["run", "--config", str(tiny_config), "--out", str(out), "--quiet"])
    assert res2.exit_code == 0
    assert before == {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}


def test_set_overrides(tiny_config: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "-c", str(tiny_config), "-o", str(out), "-q",
                              "--set", "seeds=[3]", "--set", "episodes=3", "--set", "agent.method=QL"])
    assert res.exit_code == 0, res.output
    df = pd.read_parquet(out / "runs")
    assert df.seed.unique().tolist() == [3] and len(df) == 3 and (df.method == "QL").all()


def test_different_config_into_same_dir_is_refused(tiny_config: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert runner.invoke(app, ["run", "-c", str(tiny_config), "-o", str(out), "-q",
                               "--set", "episodes=2"]).exit_code == 0
    res = runner.invoke(app, ["run", "-c", str(tiny_config), "-o", str(out), "-q", "--set", "episodes=3"])
    assert res.exit_code == 1 and "different config" in res.output


BAD_SETS = [
    (["--set", "agent.colour=red"], "agent.colour: unknown key"),
    (["--set", "episodes=many"], "episodes"),
    (["--set", "episodes=-3"], "episodes"),
    (["--set", "agent.tau=0"], "agent.tau"),
    (["--set", "agent.alpha=1.5"], "agent.alpha"),
    (["--set", "agent.alpha=0"], "agent.alpha"),
    (["--set", "detector.ema_short=26"], "ema_short"),
    (["--set", "agent.method=SARSA"], "agent.method"),
    (["--set", "seeds=[]"], "seeds"),
    (["--set", "seeds=[1,1]"], "seeds"),
    (["--set", "nonsense"], "KEY=VALUE"),
    (["--set", "world.layout=missing.yaml"], "layout file not found"),
]


@pytest.mark.parametrize(("args", "needle"), BAD_SETS)
def test_bad_overrides(tiny_config: Path, tmp_path: Path, args: list[str], needle: str) -> None:
    out = tmp_path / "never"
    res = runner.invoke(app, ["run", "-c", str(tiny_config), "-o", str(out), "-q", *args])
    assert res.exit_code == 1
    assert needle in res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_bad_files(tmp_path: Path) -> None:
    out = tmp_path / "never"
    cases = {
        "missing": (tmp_path / "nope.yaml", "not found"),
        "not yaml": (tmp_path / "bad.yaml", "not valid YAML"),
        "not a mapping": (tmp_path / "list.yaml", "mapping"),
    }
    (tmp_path / "bad.yaml").write_text("episodes: [1, 2\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    for path, needle in cases.values():
        res = runner.invoke(app, ["run", "-c", str(path), "-o", str(out), "-q"])
        assert res.exit_code == 1 and needle in res.output and "Traceback" not in res.output
        assert not out.exists()


def test_bad_layouts(tmp_path: Path) -> None:
    out = tmp_path / "never"
    for name, change, needle in [
        ("start_in_wall", {"start": [30.0, 5.0]}, "start"),
        ("blocked", {"walls": [[[150.0, 0.0], [150.0, 60.0]]]}, "cannot be reached"),
    ]:
        lay = tmp_path / f"{name}.yaml"
        lay.write_text(yaml.safe_dump(dict(CORRIDOR, **change)))
        cfg = tmp_path / f"{name}-cfg.yaml"
        cfg.write_text(yaml.safe_dump({"episodes": 2, "seeds": [0], "world": {"layout": lay.name}}))
        res = runner.invoke(app, ["run", "-c", str(cfg), "-o", str(out), "-q"])
        assert res.exit_code == 1 and needle in res.output and "Traceback" not in res.output
        assert not out.exists()


def test_help_has_examples() -> None:
    res = runner.invoke(app, ["run", "--help"])
    assert res.exit_code == 0 and "Example" in res.output
    assert runner.invoke(app, ["--version"]).output.startswith("dynrl ")


def test_results_folder_survives_a_moved_checkout() -> None:
    from dynrl_cli.experiment.store import same_config

    a = {"dynrl_version": "1", "config_hash": "h", "config": {"episodes": 5,
         "world": {"layout": "/old/place/paper.yaml", "heading_noise_rad": 0.1}}}
    b = {"dynrl_version": "2", "config_hash": "h", "config": {"episodes": 5,
         "world": {"layout": "/new/place/paper.yaml", "heading_noise_rad": 0.1}}}
    assert same_config(a, b)
    c = {**b, "config": {**b["config"], "episodes": 6}}
    assert not same_config(a, c)

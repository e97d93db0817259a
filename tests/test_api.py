"""The Python API (dynrl_cli.run, sweep, load_results) and the CLI that calls it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import PAPER_LAYOUT, REPO
from typer.testing import CliRunner

import dynrl_cli
from dynrl_cli.cli import app
from dynrl_cli.config import ConfigError
from dynrl_cli.experiment import store

SETS = {"episodes": 5, "seeds": [0, 1], "max_steps": 1500, "change.start_episode": 2,
        "change.duration_episodes": 2}


def _cli(*args: str | Path) -> str:
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.stdout


def test_run_equals_dynrl_run_with_the_same_sets(tmp_path: Path) -> None:
    cfg = REPO / "configs" / "pd.yaml"
    df = dynrl_cli.run(cfg, overrides=SETS, out=tmp_path / "api")
    sets = [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]
    _cli("run", "-c", cfg, "-o", tmp_path / "cli", "-q", *sets)
    cli_df = dynrl_cli.load_results(tmp_path / "cli")
    assert isinstance(df, pd.DataFrame) and len(df) == 2 * 5
    pd.testing.assert_frame_equal(df, cli_df)
    # both wrote the same run files (the same keys), readable by pandas directly
    assert store.completed_keys(tmp_path / "api") == store.completed_keys(tmp_path / "cli")
    pd.testing.assert_frame_equal(df, pd.read_parquet(tmp_path / "cli" / "runs")
                                  .sort_values(["run_key", "episode"]).reset_index(drop=True))


def test_run_from_a_mapping_with_yaml_strings(tmp_path: Path) -> None:
    data = yaml.safe_load((REPO / "configs" / "pd.yaml").read_text())
    data["world"]["layout"] = str(PAPER_LAYOUT)
    df = dynrl_cli.run(data, overrides=["episodes=3", "seeds=[4]", "agent.method=QL"],
                       out=tmp_path / "m")
    assert df.seed.unique().tolist() == [4] and (df.method == "QL").all() and len(df) == 3
    with pytest.raises(ConfigError, match="did you mean agent.alpha"):
        dynrl_cli.run(data, overrides={"agent.alpah": 0.2}, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_a_run_folder_describes_itself(tmp_path: Path) -> None:
    out = tmp_path / "r"
    dynrl_cli.run(REPO / "configs" / "pd.yaml", overrides=SETS, out=out)
    files = sorted((out / "runs").glob("*.parquet"))
    saved = yaml.safe_load((out / "config.yaml").read_text())["config"]
    for f in files:
        meta = pq.read_schema(f).metadata
        assert json.loads(meta[store.CONFIG_METADATA_KEY.encode()]) == json.loads(json.dumps(saved))
        assert store.read_run_config(f)["episodes"] == 5
    rows = store.read_manifest(out)
    assert sorted(r["key"] for r in rows) == sorted(p.stem for p in files)
    assert all(r["steps"] > 0 and r["seed"] in (0, 1) for r in rows)


def _sweep_file(folder: Path) -> Path:
    base = yaml.safe_load((REPO / "configs" / "pd.yaml").read_text())
    base["world"]["layout"] = str(PAPER_LAYOUT)
    (folder / "base.yaml").write_text(yaml.safe_dump(base))
    p = folder / "sw.yaml"
    p.write_text(yaml.safe_dump({"base": "base.yaml", "grid": {"agent.method": ["QL", "PD"]},
                                 "seeds": [0, 1]}))
    return p


def test_sweep_equals_dynrl_sweep_and_names_need_no_quoting(tmp_path: Path) -> None:
    sw = _sweep_file(tmp_path)
    sets = {"episodes": 4, "max_steps": 1500}
    df = dynrl_cli.sweep(sw, out=tmp_path / "api", workers=1, overrides=sets)
    _cli("sweep", "-c", sw, "-o", tmp_path / "cli", "-q", "-w", "1", "--set", "episodes=4",
         "--set", "max_steps=1500")
    pd.testing.assert_frame_equal(df, dynrl_cli.load_results(tmp_path / "cli"))
    # one column per quantity: the swept agent.method is the method column
    assert "method" in df.columns and "change_start" in df.columns
    assert not {"agent_method", "agent.method", "change_start_episode"} & set(df.columns)
    assert len(set(df.columns)) == len(df.columns)
    assert sorted(df.query("method == 'QL'").seed.unique()) == [0, 1]
    # on disk the column keeps its dotted name
    assert "agent.method" in pq.read_schema(next((tmp_path / "api" / "runs").glob("*.parquet"))).names


def test_json_summaries(tmp_path: Path) -> None:
    out = json.loads(_cli("run", "-c", REPO / "configs" / "pd.yaml", "-o", tmp_path / "j", "-q",
                          "--json", "--set", "episodes=3", "--set", "seeds=[0]",
                          "--set", "max_steps=1500"))
    assert out["runs"] == 1 and out["summary"][0]["method"] == "PD"
    assert out["summary"][0]["steps_after_start"] is None  # the change (1500) never comes
    sw = _sweep_file(tmp_path)
    res = json.loads(_cli("sweep", "-c", sw, "-o", tmp_path / "js", "-q", "-w", "1", "--json",
                          "--set", "episodes=3", "--set", "max_steps=1500"))
    assert res["runs"] == 4 and [p["values"]["agent.method"] for p in res["points"]] == ["QL", "PD"]


def test_cli_help_short_option_suggestions_and_set_errors(tmp_path: Path) -> None:
    r = CliRunner()
    for args in (["-h"], ["run", "-h"], ["sweep", "-h"], ["config", "-h"]):
        res = r.invoke(app, args)
        assert res.exit_code == 0 and "Usage" in res.output, args
    res = r.invoke(app, ["run", "-c", str(REPO / "configs" / "pd.yaml"), "-o", str(tmp_path / "e"),
                         "--set", "agent.metod=QL"])
    assert res.exit_code == 1 and "did you mean agent.method?" in res.output
    res = r.invoke(app, ["run", "-c", str(REPO / "configs" / "pd.yaml"), "-o", str(tmp_path / "e"),
                         "--set", "agent.tau=-1"])
    assert res.exit_code == 1
    assert res.output.startswith("error: --set agent.tau:"), res.output
    assert "pd.yaml" not in res.output.splitlines()[0]
    sw = _sweep_file(tmp_path)
    res = r.invoke(app, ["sweep", "-c", str(sw), "-o", str(tmp_path / "s"), "--set", "agent.tau=-1",
                         "--set", "agent.alpah=0.2"])
    assert res.exit_code == 1 and not (tmp_path / "s").exists()
    lines = res.output.splitlines()
    assert lines[0].startswith("error: ")
    assert any(ln.endswith("--set agent.tau: Input should be greater than 0 (got -1)")
               for ln in lines), lines
    assert any(ln.endswith("--set agent.alpah: unknown key (did you mean agent.alpha?)")
               for ln in lines), lines


def test_warning_when_the_change_never_starts(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["run", "-c", str(REPO / "configs" / "pd.yaml"), "-o",
                                   str(tmp_path / "w"), "-q", "--set", "episodes=3",
                                   "--set", "seeds=[0]", "--set", "max_steps=1500"])
    assert res.exit_code == 0
    assert ("warning: change.start_episode (1500) is not before the last episode (2): the "
            "environment never changes") in res.stderr


def test_import_stays_light() -> None:
    code = ("import sys, dynrl_cli; heavy = [m for m in ('pandas', 'pyarrow', 'numba', "
            "'dynrl_cli.api', 'dynrl_cli.experiment.engine') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert callable(dynrl_cli.run) and callable(dynrl_cli.sweep) and callable(dynrl_cli.load_results)


def test_load_results_reads_a_filtered_part_of_run_and_sweep_folders(tmp_path: Path) -> None:
    """dynrl_cli.load_results: the whole table as the run files hold it, or the part the
    filters keep, read from the footers and the matching files only; dotted names renamed."""
    from dynrl_cli.analysis.synthetic import SETTING_KEY, write_synthetic

    sw, extra = tmp_path / "sweep", tmp_path / "control"
    write_synthetic(sw, seeds=3, starts=(50, 150), settings=2, episodes=200, duration=20, snapshots=False)
    write_synthetic(extra, seeds=2, starts=(), episodes=200, nochange=True, snapshots=False, seed=1)
    whole = (pd.read_parquet(sw / "runs").sort_values(["run_key", "episode"]).reset_index(drop=True)
             .rename(columns=lambda c: c.replace(".", "_")))
    df = dynrl_cli.load_results(sw)
    pd.testing.assert_frame_equal(df, whole[df.columns], check_dtype=False, check_categorical=False)
    assert SETTING_KEY.replace(".", "_") in df.columns and SETTING_KEY not in df.columns
    part = dynrl_cli.load_results(sw, methods="PD", starts=[150], seeds=(1, 3), episodes=range(100, 120),
                                  columns=["run_key", "seed", "episode", "steps", SETTING_KEY])
    assert list(part.columns) == ["run_key", "seed", "episode", "steps", SETTING_KEY.replace(".", "_")]
    assert len(part) == 2 * 2 * 20 and sorted(part.seed.unique()) == [1, 2]  # 2 seeds x 2 settings x 20 ep.
    assert part.episode.between(100, 119).all()
    want = whole[(whole.method == "PD") & (whole.change_start == 150) & whole.seed.between(1, 2)
                 & whole.episode.between(100, 119)]
    np.testing.assert_array_equal(part.steps.to_numpy(), want.steps.to_numpy())
    both = dynrl_cli.load_results([sw, extra], kinds="none")
    assert set(both.change_kind) == {"none"} and len(both) == 2 * 2 * 200  # only the control folder's
    assert dynrl_cli.load_results(sw, seeds=[7]).empty
    bad = sorted((sw / "runs").glob("*.parquet"))[0]
    bad.write_bytes(b"not parquet")
    with pytest.raises(store.ResultsReadError, match="is damaged.*delete it"):
        dynrl_cli.load_results(sw)
    with pytest.raises(FileNotFoundError, match="no results"):
        dynrl_cli.load_results(tmp_path / "nothing")


def test_python_api_warns_through_warnings_and_logging(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    import logging

    cfg = REPO / "configs" / "pd.yaml"
    sets = {"episodes": 3, "seeds": [0], "max_steps": 1500}
    with pytest.warns(dynrl_cli.DynrlWarning, match="the environment never changes"):
        dynrl_cli.run(cfg, overrides=sets, out=tmp_path / "w")
    with caplog.at_level(logging.INFO, logger="dynrl_cli"), \
            pytest.warns(dynrl_cli.DynrlWarning):
        dynrl_cli.run(cfg, overrides=sets, out=tmp_path / "w")  # again: the run is already there
    assert any("1 of 1 runs already in" in r.getMessage() for r in caplog.records), caplog.records


def test_python_api_errors_name_arguments_not_flags(tmp_path: Path) -> None:
    cfg = REPO / "configs" / "pd.yaml"
    with pytest.raises(ConfigError) as info:
        dynrl_cli.run(cfg, overrides={"agent.tau": -1}, out=tmp_path / "e")
    assert str(info.value).startswith("overrides['agent.tau']: "), info.value
    assert "--set" not in str(info.value)
    dynrl_cli.run(cfg, overrides={"episodes": 2, "seeds": [0], "max_steps": 200}, out=tmp_path / "a")
    with pytest.raises(store.ResultsDirError) as other:
        dynrl_cli.run(cfg, overrides={"episodes": 3, "seeds": [0], "max_steps": 200}, out=tmp_path / "a")
    assert "--" not in str(other.value) and "force=True" in str(other.value), other.value

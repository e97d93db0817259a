"""`dynrl config show` (dynrl_cli/cli/config_show.py), good and bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import REPO, cli_fails
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.config import RunConfig, load_run_config

runner = CliRunner()


_fails = cli_fails


# ---------------------------------------------------------------------------------------
# dynrl config show


def test_config_show_prints_the_resolved_config(tiny_config: Path) -> None:
    res = runner.invoke(app, ["config", "show", str(tiny_config), "--set", "agent.tau=0.2",
                              "-s", "seeds=[4, 5]"])
    assert res.exit_code == 0, res.output
    shown = yaml.safe_load(res.output)
    cfg, _ = load_run_config(tiny_config, ["agent.tau=0.2", "seeds=[4, 5]"])
    assert shown == cfg.model_dump(mode="json")
    assert shown["agent"]["tau"] == 0.2 and shown["seeds"] == [4, 5]
    assert shown["detector"]["ema_long"] == 26  # defaults filled in
    assert "seeds: [4, 5]" in res.output        # lists on one line, sections as blocks


def test_config_show_output_is_a_config_run_accepts(tmp_path: Path) -> None:
    res = runner.invoke(app, ["config", "show", str(REPO / "configs" / "pd.yaml")])
    assert res.exit_code == 0, res.output
    again = tmp_path / "configs" / "again.yaml"   # next to the original: same layout path
    again.parent.mkdir()
    again.write_text(res.output)
    cfg, _ = load_run_config(again)
    assert cfg == load_run_config(REPO / "configs" / "pd.yaml")[0]


def test_config_show_of_an_empty_file_is_the_defaults(tmp_path: Path) -> None:
    p = tmp_path / "empty.yaml"
    p.write_text("")
    res = runner.invoke(app, ["config", "show", str(p)])
    assert res.exit_code == 0
    assert RunConfig.model_validate(yaml.safe_load(res.output)) == RunConfig()


@pytest.mark.parametrize(("sets", "phrases"), [
    (["agent.colour=red"], ["agent.colour: unknown key"]),
    (["agent.tau=-1"], ["agent.tau: Input should be greater than 0 (got -1)"]),
    (["agent.tau=-1", "episodes=0"], ["agent.tau:", "episodes:"]),
    (["tau"], ["expected KEY=VALUE"]),
])
def test_config_show_bad_values(tiny_config: Path, sets: list[str], phrases: list[str]) -> None:
    args = ["config", "show", str(tiny_config)]
    for s in sets:
        args += ["--set", s]
    out = _fails(args, *phrases)
    assert out.count("error: ") == len(phrases)  # one line per problem


def test_config_show_bad_files(tmp_path: Path) -> None:
    _fails(["config", "show", str(tmp_path / "nope.yaml")], "config file not found")
    bad = tmp_path / "bad.yaml"
    bad.write_text("agent: [1\n")
    _fails(["config", "show", str(bad)], "is not valid YAML at line")
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    _fails(["config", "show", str(lst)], "must hold a mapping")


def test_config_without_a_subcommand_shows_help() -> None:
    res = runner.invoke(app, ["config"])
    assert "show" in res.output and "Traceback" not in res.output

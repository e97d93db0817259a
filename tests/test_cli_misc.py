"""`dynrl config show`, `dynrl layout` and shell completion, good and bad input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT, REPO
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.config import RunConfig, load_run_config

runner = CliRunner()


def _fails(args: list[str], *phrases: str) -> str:
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("error: ") for ln in lines), res.output
    for p in phrases:
        assert p in res.output, res.output
    return res.output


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


# ---------------------------------------------------------------------------------------
# dynrl layout


def test_layout_validates_and_prints_both_path_lengths(tmp_path: Path) -> None:
    png = tmp_path / "fig" / "room.png"
    res = runner.invoke(app, ["layout", str(PAPER_LAYOUT), "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert "layout 'paper' is valid for an agent of radius 25 mm" in res.output
    before = float(res.output.split("before the change:")[1].split("mm")[0])
    after = float(res.output.split("after the change:")[1].split("mm")[0])
    # docs/assumptions.md: 375 mm and 827 mm exactly; the 2.5 mm grid is slightly long
    assert 375 <= before <= 385 and 827 <= after <= 850
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"drawing in {png}" in res.output


def test_layout_radius_changes_the_check(tmp_path: Path) -> None:
    # a 120 mm gap lets a 50 mm disc through but not a 130 mm one
    room = {**CORRIDOR, "room": {"width": 300.0, "height": 120.0},
            "start": [30.0, 60.0], "goal": {"x_min": 255.0, "y_min": 0.0, "x_max": 300.0, "y_max": 120.0}}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(room))
    assert runner.invoke(app, ["layout", str(p)]).exit_code == 0
    _fails(["layout", str(p), "--radius", "65"], "not inside the room")


def test_layout_warns_when_the_change_changes_nothing(corridor_layout: Path) -> None:
    res = runner.invoke(app, ["layout", str(corridor_layout)])
    assert res.exit_code == 0, res.output
    assert "note: the change does not lengthen the shortest path" in res.output


def _room(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(PAPER_LAYOUT.read_text())
    data.update(changes)
    p = tmp_path / "room.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_layout_bad_rooms(tmp_path: Path) -> None:
    _fails(["layout", str(tmp_path / "nope.yaml")], "layout file not found")
    _fails(["layout", str(_room(tmp_path, start=[200.0, 240.0]))], "lies inside a wall")
    _fails(["layout", str(_room(tmp_path, start=[10.0, 10.0]))], "is not inside the room")
    closed = [[[0.0, 300.0], [500.0, 300.0]]]
    _fails(["layout", str(_room(tmp_path, walls=closed))], "the goal cannot be reached before the change")
    _fails(["layout", str(_room(tmp_path, colour="red"))], "colour")
    _fails(["layout", str(_room(tmp_path, goal={"x_min": 1, "x_max": 0, "y_min": 0, "y_max": 1}))],
           "x_min < x_max")


def test_layout_given_a_run_config_says_so() -> None:
    out = _fails(["layout", str(REPO / "configs" / "pd.yaml")], "Field required")
    assert "looks like a run config, not a layout" in out and "world.layout" in out


@pytest.mark.parametrize(("opts", "phrase"), [
    (["--radius", "0"], "--radius 0.0: must be in (0, 100] mm"),
    (["--radius", "101"], "must be in (0, 100] mm"),
    (["--out", "room.xyz"], "--out room.xyz: needs a picture file name ending in .png"),
])
def test_layout_bad_options(opts: list[str], phrase: str, tmp_path: Path) -> None:
    _fails(["layout", str(PAPER_LAYOUT), *opts], phrase)
    assert not (tmp_path / "room.xyz").exists()


def test_layout_unwritable_out(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    out = _fails(["layout", str(PAPER_LAYOUT), "--out", str(blocker / "sub" / "room.png")],
                 f"{blocker} is a file, not a folder")
    assert "shortest path" not in out  # refused before any work
    _fails(["layout", str(PAPER_LAYOUT), "--out", str(tmp_path)], "is a folder")


# ---------------------------------------------------------------------------------------
# shell completion (Typer's; see docs/quickstart.md)


def _dynrl() -> str:
    exe = Path(sys.executable).parent / "dynrl"
    if not exe.is_file():
        pytest.skip("the dynrl console script is not installed next to this Python")
    return str(exe)


def test_completion_script_and_completions() -> None:
    exe = _dynrl()
    env = {k: v for k, v in os.environ.items() if not k.startswith("_DYNRL")}
    script = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "source_bash"},
                            capture_output=True, text=True, timeout=60)
    assert script.returncode == 0 and "complete -o default -F _dynrl_completion dynrl" in script.stdout
    zsh = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "source_zsh"},
                         capture_output=True, text=True, timeout=60)
    assert "#compdef dynrl" in zsh.stdout
    words = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "complete_bash",
                                       "COMP_WORDS": "dynrl con", "COMP_CWORD": "1"},
                           capture_output=True, text=True, timeout=60)
    assert words.stdout.split() == ["config"]
    opts = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "complete_bash",
                                      "COMP_WORDS": "dynrl layout x --ra", "COMP_CWORD": "3"},
                          capture_output=True, text=True, timeout=60)
    assert "--radius" in opts.stdout.split()


def test_completion_options_are_on() -> None:
    res = runner.invoke(app, ["--help"])
    assert "--install-completion" in res.output and "--show-completion" in res.output


def test_help_paragraphs_are_reflowed_and_examples_kept() -> None:
    from dynrl_cli.cli import _reflow

    doc = "First line\nof a paragraph.\n\nExample:\n\n    dynrl run --config a.yaml\n    dynrl plot x"
    assert _reflow(doc) == ("First line of a paragraph.\n\nExample:\n\n"
                            "    dynrl run --config a.yaml\n    dynrl plot x")
    # and the registered commands carry the reflowed text: no paragraph breaks mid-line
    from dynrl_cli.cli import app

    run = next(c for c in app.registered_commands if c.callback and c.callback.__name__ == "run")
    assert run.help is not None and "\nfile per seed" not in run.help
    assert "one Parquet file per seed" in run.help

"""`dynrl layout` (dynrl_cli/cli/layout.py), good and bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT, REPO, cli_fails
from typer.testing import CliRunner

from dynrl_cli.cli import app

runner = CliRunner()


_fails = cli_fails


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

"""Layouts: the paper room, shortest paths, and rejection of unusable rooms."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT

from dynrl_cli.world.geometry import shortest_path_length
from dynrl_cli.world.layout import LayoutError, load_layout
from dynrl_cli.world.schedule import progress
from dynrl_cli.world.validate import validate_layout


def test_paper_room_paths_before_and_after() -> None:
    lay = load_layout(PAPER_LAYOUT)
    validate_layout(lay, 25.0)
    before = shortest_path_length(lay, 0.0, 25.0)
    after = shortest_path_length(lay, 1.0, 25.0)
    # straight up the right side from (450, 50) to y = 425: 375 mm
    assert before == pytest.approx(375.0, abs=3.0)
    # the detour through the left gap is more than twice as long
    assert after > 2 * before


def test_corridor_path_is_the_straight_line(corridor_layout: Path) -> None:
    lay = load_layout(corridor_layout)
    assert shortest_path_length(lay, 0.0, 25.0) == pytest.approx(225.0, abs=2.0)


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "room.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_start_inside_wall_is_rejected(tmp_path: Path) -> None:
    bad = dict(CORRIDOR, start=[30.0, 10.0])
    with pytest.raises(LayoutError, match="start"):
        validate_layout(load_layout(_write(tmp_path, bad)), 25.0)


def test_start_hit_by_moving_wall_is_rejected(tmp_path: Path) -> None:
    bad = dict(CORRIDOR, changing_wall={"fixed_end": [30.0, 60.0], "free_end": [30.0, 60.0],
                                        "final_free_end": [30.0, 20.0]})
    with pytest.raises(LayoutError, match="start"):
        validate_layout(load_layout(_write(tmp_path, bad)), 25.0)


def test_unreachable_goal_is_rejected(tmp_path: Path) -> None:
    bad = dict(CORRIDOR, walls=[[[150.0, 0.0], [150.0, 60.0]]])
    with pytest.raises(LayoutError, match="cannot be reached"):
        validate_layout(load_layout(_write(tmp_path, bad)), 25.0)


def test_goal_blocked_only_after_change_is_rejected(tmp_path: Path) -> None:
    bad = dict(CORRIDOR, changing_wall={"fixed_end": [150.0, 0.0], "free_end": [150.0, 0.0],
                                        "final_free_end": [150.0, 60.0]})
    with pytest.raises(LayoutError, match="after the change"):
        validate_layout(load_layout(_write(tmp_path, bad)), 25.0)


def test_bad_layout_files(tmp_path: Path) -> None:
    with pytest.raises(LayoutError, match="not found"):
        load_layout(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("start: [1, 2\n")
    with pytest.raises(LayoutError, match="not valid YAML"):
        load_layout(p)
    p.write_text(yaml.safe_dump(dict(CORRIDOR, colour="red")))
    with pytest.raises(LayoutError, match="colour"):
        load_layout(p)


def test_schedule_extend() -> None:
    # wall initial up to t_ES, one new length per episode, final from t_EE = t_ES + 175
    assert progress("extend", 0, 50, 175) == 0.0
    assert progress("extend", 50, 50, 175) == 0.0
    assert progress("extend", 51, 50, 175) == pytest.approx(1 / 175)
    assert progress("extend", 225, 50, 175) == 1.0
    assert progress("extend", 4000, 50, 175) == 1.0
    values = [progress("extend", e, 50, 175) for e in range(50, 226)]
    assert len(set(values)) == 176 and values == sorted(values)
    assert progress("none", 4000, 50, 175) == 0.0
    assert progress("extend", 10, 10, 0) == 1.0  # an abrupt change

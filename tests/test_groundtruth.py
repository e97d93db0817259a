"""Ground truth: shortest-path fields on small rooms, optimal actions, affected states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT

from dynrl_cli.world.geometry import distance_field
from dynrl_cli.world.groundtruth import affected_states, optimal_actions
from dynrl_cli.world.layout import load_layout


def test_corridor_distance_field_is_linear(corridor_layout: Path) -> None:
    lay = load_layout(corridor_layout)
    dist, res = distance_field(lay, 0.0, 25.0)
    j = int(30 / res)  # the corridor's centre line
    xs = (np.arange(dist.shape[0]) + 0.5) * res
    inside = (xs >= 25) & (xs <= 255)
    # distance to the goal edge x = 255 falls linearly with x along the corridor
    assert np.allclose(dist[inside, j], np.maximum(0.0, 255 - xs[inside]), atol=res)
    # where the disc cannot stand, the field is infinite
    assert np.isinf(dist[:, 0]).all()


def test_wall_forces_a_detour(tmp_path: Path) -> None:
    # a 200 x 200 room, goal at the top, a wall across with a gap on the left: points just
    # below the wall on the right must walk to the gap and back
    room = {"room": {"width": 200.0, "height": 200.0}, "grid": {"nx": 4, "ny": 4},
            "start": [150.0, 30.0], "goal": {"x_min": 0, "y_min": 170, "x_max": 200, "y_max": 200},
            "walls": [[[70.0, 100.0], [200.0, 100.0]]],
            "changing_wall": {"fixed_end": [0.0, 0.0], "free_end": [0.0, 0.0],
                              "final_free_end": [0.0, 0.0]}}
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(room))
    lay = load_layout(p)
    dist, res = distance_field(lay, 0.0, 25.0)
    d = dist[int(150 / res), int(60 / res)]
    # straight up would be 110 mm; round the wall end at (70, 100): ~89 mm to the end's
    # circle, a short arc, then ~85 mm up to y = 170, about 195 mm
    assert 185 < d < 215
    open_room = lay.model_copy(update={"walls": []})
    d_open = distance_field(open_room, 0.0, 25.0)[0][int(150 / res), int(60 / res)]
    assert d_open == pytest.approx(110, abs=2 * res)


def test_optimal_actions_point_up_the_right_side_before_the_change() -> None:
    lay = load_layout(PAPER_LAYOUT)
    a = optimal_actions(lay, 0.0)
    # the column x in [450, 475), below the wall, heads straight up (action 2 = 90 deg)
    assert all(a[j * 20 + 18] == 2 for j in range(1, 9))
    # above the wall the top rows head right, towards the goal corner
    assert all(a[17 * 20 + i] == 0 for i in range(2, 14))


def test_affected_states_of_the_default_change() -> None:
    lay = load_layout(PAPER_LAYOUT)
    m = affected_states(lay).reshape(20, 20)  # [j, i]
    # nothing above the wall changes: the route from there never used the gap
    assert not m[10:].any()
    # below the wall, every cell right of the left gap's approach now heads left
    assert m[1:9, 4:19].all()
    # the leftmost column already used the left gap before the change
    assert not m[5:9, 1].any()
    assert m.sum() == pytest.approx(131, abs=0)


def test_goal_change_affects_states_above_the_wall() -> None:
    lay = load_layout(PAPER_LAYOUT)
    assert lay.goal_after is not None
    m = affected_states(lay, before=0.0, after=0.0, goal_after=lay.goal_after).reshape(20, 20)
    assert m[12:17, 3:17].all()  # the top half now heads left, to the new goal


def test_corridor_layout_in_conftest_is_valid() -> None:
    assert CORRIDOR["grid"]["nx"] == 12


def test_affected_by_change_for_each_kind() -> None:
    from dynrl_cli.world.groundtruth import affected_by_change

    lay = load_layout(PAPER_LAYOUT)
    wall = affected_states(lay, 25.0, 25.0, 0.0, 1.0)
    assert wall.sum() > 0
    for kind in ("extend", "abrupt", "retract"):  # the wall at its initial and final length
        assert np.array_equal(affected_by_change(lay, kind), wall)
    goal = affected_by_change(lay, "goal")
    assert np.array_equal(goal, affected_states(lay, 25.0, 25.0, 0.0, 0.0, lay.goal_after))
    assert goal.sum() > 0 and not np.array_equal(goal, wall)
    assert not affected_by_change(lay, "none").any()
    no_goal_after = lay.model_copy(update={"goal_after": None})
    assert not affected_by_change(no_goal_after, "goal").any()
    m = affected_by_change(lay, "extend")
    assert m is affected_by_change(lay, "extend")  # cached, and so read-only
    with pytest.raises(ValueError):
        m[0] = True
    with pytest.raises(ValueError, match="change kind"):
        affected_by_change(lay, "shrink")

"""The room as data: outer walls, internal walls, start, goal area and the changing wall.

A layout is a YAML file (see ``configs/layouts/paper.yaml``). Units are millimetres,
origin bottom-left, x to the right and y up. The outer walls are implied by the room
size. Geometry checks that need the agent's size (start or goal inside a wall, goal
unreachable) live in :func:`dynrl_cli.world.validate.validate_layout`, which the runner
calls before any run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

# Strict types, as in run configs: "450" is not a number, true not a count (an int is a
# valid float). Per field rather than the whole model, so that a YAML list still reads as
# a point (a strict model takes only tuples for tuple fields).
Num = Annotated[float, Strict()]
Count = Annotated[int, Strict()]
Text = Annotated[str, Strict()]
Point = tuple[Num, Num]
Segment = tuple[Point, Point]


#: Largest room side, mm: the path checks walk a 2.5 mm grid over the room.
MAX_ROOM_MM = 5000.0
#: The reward of the step whose end point lies in the goal area (every other step: 0).
GOAL_REWARD = 10.0


class _Frozen(BaseModel):
    # every coordinate finite: a NaN or infinite wall end would silently remove the wall
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Room(_Frozen):
    """Size of the rectangular room, in mm."""

    width: Num = Field(500.0, gt=0, le=MAX_ROOM_MM, description="Room width in mm, in (0, 5000].")
    height: Num = Field(500.0, gt=0, le=MAX_ROOM_MM, description="Room height in mm, in (0, 5000].")


class Grid(_Frozen):
    """The state grid: equal cells over the room."""

    nx: Count = Field(20, ge=1, le=200, description="Cells along x.")
    ny: Count = Field(20, ge=1, le=200, description="Cells along y.")


class GoalArea(_Frozen):
    """Axis-aligned goal rectangle; the episode ends when the agent centre is inside."""

    x_min: Num
    y_min: Num
    x_max: Num
    y_max: Num

    @model_validator(mode="after")
    def _ordered(self) -> GoalArea:
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError("goal needs x_min < x_max and y_min < y_max")
        return self


class ChangingWall(_Frozen):
    """A wall segment whose free end moves from ``free_end`` to ``final_free_end``."""

    fixed_end: Point
    free_end: Point
    final_free_end: Point


class Layout(_Frozen):
    """A room: outer walls from ``room``, internal ``walls``, and one changing wall."""

    name: Text = "room"
    room: Room = Room()
    grid: Grid = Grid()
    start: Point
    goal: GoalArea
    walls: list[Segment] = Field(default_factory=list)
    changing_wall: ChangingWall
    goal_after: GoalArea | None = None

    def outer_walls(self) -> list[Segment]:
        w, h = self.room.width, self.room.height
        return [((0.0, 0.0), (w, 0.0)), ((w, 0.0), (w, h)), ((w, h), (0.0, h)), ((0.0, h), (0.0, 0.0))]

    def fixed_segments(self) -> np.ndarray:
        """All walls that never move, as an array of shape (W, 4): x1, y1, x2, y2."""
        segs = self.outer_walls() + list(self.walls)
        return np.array([[a[0], a[1], b[0], b[1]] for a, b in segs], dtype=np.float64)

    def changing_segment(self, progress: float) -> np.ndarray:
        """The changing wall at ``progress`` in [0, 1] of its change, shape (4,)."""
        cw = self.changing_wall
        fx = cw.free_end[0] + progress * (cw.final_free_end[0] - cw.free_end[0])
        fy = cw.free_end[1] + progress * (cw.final_free_end[1] - cw.free_end[1])
        return np.array([cw.fixed_end[0], cw.fixed_end[1], fx, fy], dtype=np.float64)

    def cell_size(self) -> tuple[float, float]:
        return self.room.width / self.grid.nx, self.room.height / self.grid.ny

    @property
    def n_states(self) -> int:
        return self.grid.nx * self.grid.ny


#: The paper's room, shipped with the package: the layout when none is named.
DEFAULT_LAYOUT = Path(__file__).resolve().parents[1] / "layouts" / "paper.yaml"


class LayoutError(ValueError):
    """A layout file that cannot be used; the message names the file and the problem."""


def load_layout(path: str | Path) -> Layout:
    """Read and validate a layout YAML file (schema only; see
    :func:`dynrl_cli.world.validate.validate_layout`)."""
    from pydantic import ValidationError

    from dynrl_cli.yamlio import YamlError, read_yaml_file, show

    p = Path(path)
    if not p.exists():
        raise LayoutError(f"layout file not found: {p}")
    try:
        data = read_yaml_file(p, f"layout file {p}")
    except YamlError as exc:
        raise LayoutError(str(exc)) from None
    if not isinstance(data, dict):
        raise LayoutError(f"layout file {p} must hold a mapping (start, goal, walls, ...)")
    try:
        return Layout.model_validate(data)
    except ValidationError as exc:
        lines = []
        for e in exc.errors():
            msg = e["msg"]
            if e["type"] == "finite_number":
                msg = "Input should be a finite number (not .nan or .inf)"
            got = "" if e["type"] in ("missing", "extra_forbidden") else f" (got {show(e.get('input'))})"
            lines.append(f"layout file {p}: {'.'.join(str(x) for x in e['loc'])}: {msg}{got}")
        raise LayoutError("\n".join(lines)) from None


def layout_warnings(layout: Layout, where: str = "layout") -> list[str]:
    """Walls that are legal but probably a mistake: a fixed wall of zero length, or any wall
    reaching outside the room (a changing wall of zero length is a room without one)."""
    w, h = layout.room.width, layout.room.height
    out = []
    cw = layout.changing_wall
    named = [(f"walls[{i}]", seg) for i, seg in enumerate(layout.walls)]
    named += [("changing_wall (initial)", (cw.fixed_end, cw.free_end)),
              ("changing_wall (final)", (cw.fixed_end, cw.final_free_end))]
    for label, (a, b) in named:
        if a == b and label.startswith("walls"):  # a changing wall may start (or stay) at zero
            out.append(f"{where}: {label} has zero length; it is no wall")
        elif not all(0.0 <= x <= w and 0.0 <= y <= h for x, y in (a, b)):
            out.append(f"{where}: {label} {a} -> {b} reaches outside the room "
                       f"(0..{w:g} x 0..{h:g} mm); the agent never meets that part")
    return out

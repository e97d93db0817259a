"""Whether the agent can use a room: the checks that need its size and path finding.

:func:`validate_layout` runs before any run (and in ``dynrl layout``): the start and the
goal area must hold the disc, and the goal must be reachable before and after the change.
It lives apart from :mod:`dynrl_cli.world.layout` (the room as data) because it needs the
geometry of :mod:`dynrl_cli.world.geometry` (whether the goal is reachable: a flood fill,
the same answer as the shortest path's finiteness), which itself reads layouts.
"""

from __future__ import annotations

import numpy as np

from dynrl_cli.world.geometry import goal_reachable, point_segment_distance
from dynrl_cli.world.layout import Layout, LayoutError


def validate_layout(layout: Layout, radius: float, where: str = "layout") -> None:
    """Reject a layout the agent cannot use: start or goal inside a wall, goal unreachable.

    Checked at the wall's initial and final positions (and at the start point for every
    position in between, since the agent stands there when the wall moves).

    Raises:
        LayoutError: naming the problem.
    """
    w, h = layout.room.width, layout.room.height
    sx, sy = layout.start
    if not (radius <= sx <= w - radius and radius <= sy <= h - radius):
        raise LayoutError(f"{where}: start {layout.start} is not inside the room (radius {radius})")
    fixed = layout.fixed_segments()
    distance = point_segment_distance.py_func  # the same formula, uncompiled: 66 calls
    for progress in np.linspace(0.0, 1.0, 11):
        segs = np.vstack([fixed, layout.changing_segment(float(progress))[None, :]])
        d = min(distance(sx, sy, *map(float, s)) for s in segs)
        if d < radius:
            raise LayoutError(
                f"{where}: start {layout.start} lies inside a wall "
                f"(needs {radius} mm clearance, has {d:.1f} mm at change progress {progress:.1f})"
            )
    g = layout.goal
    if g.x_max <= radius or g.x_min >= w - radius or g.y_max <= radius or g.y_min >= h - radius:
        raise LayoutError(f"{where}: goal area {g} cannot hold the agent centre")
    for progress, label in ((0.0, "before"), (1.0, "after")):
        if not goal_reachable(layout, progress, radius):
            raise LayoutError(f"{where}: the goal cannot be reached {label} the change")
    if layout.goal_after is not None:
        moved = layout.model_copy(update={"goal": layout.goal_after})
        if not goal_reachable(moved, 0.0, radius):
            raise LayoutError(f"{where}: goal_after cannot be reached")

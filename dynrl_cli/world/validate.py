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


def triangle_distance(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float],
                      c: tuple[float, float]) -> float:
    """Distance from point ``p`` to the closed triangle ``abc`` (0 inside; a degenerate
    triangle is the segments between its corners)."""
    distance = point_segment_distance.py_func
    px, py = p

    def side(u: tuple[float, float], v: tuple[float, float]) -> float:
        return (v[0] - u[0]) * (py - u[1]) - (v[1] - u[1]) * (px - u[0])

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if area != 0.0 and ((s1 >= 0 and s2 >= 0 and s3 >= 0) or (s1 <= 0 and s2 <= 0 and s3 <= 0)):
        return 0.0
    return float(min(distance(px, py, *u, *v) for u, v in ((a, b), (b, c), (c, a))))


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
    distance = point_segment_distance.py_func  # the same formula, uncompiled: a few calls
    d_fixed = min(distance(sx, sy, *map(float, s)) for s in fixed)
    # the changing wall covers, over its change, the triangle of its fixed end and the
    # path of its free end: the start's clearance is its distance to that whole region,
    # not to a few sampled positions (a wall sweeping the room passes between samples)
    cw = layout.changing_wall
    d_swept = triangle_distance((sx, sy), cw.fixed_end, cw.free_end, cw.final_free_end)
    d = min(d_fixed, d_swept)
    if d < radius:
        progress = 0.0
        if d_swept < d_fixed:  # name the stage of the change that is in the way
            ps = np.linspace(0.0, 1.0, 1001)
            progress = float(ps[int(np.argmin([distance(sx, sy, *map(float, layout.changing_segment(float(p))))
                                                for p in ps]))])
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

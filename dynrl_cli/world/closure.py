"""When a change takes effect for the disc: the *closure* episode, from the geometry alone.

A change's schedule says when the wall starts to move (t_ES) and when it stops (t_EE), but
for the agent the change only matters once its shortest path (of the disc's centre, walls
dilated by its radius: configuration space) differs from the one before the change. For
the paper room (175-episode ramp) the wall's free end moves 0.857 mm per episode; the gap
between it and the right outer wall becomes narrower than the 50 mm disc in episode
t_ES + 117 (`dynrl layout` prints it); before that the path only bends a few millimetres
around the wall's end cap.

The shortest path comes from :func:`dynrl_cli.world.geometry.shortest_path_length` on a
fine grid (``RES`` mm). A path "differs" when its length changes by more than
``REL_TOL`` of the pre-change length: the grid's own error (16-neighbourhood paths are up
to about 2.6 % longer than straight ones) is below that, so a few millimetres of bend
around an end cap do not count, a closed gap (the detour around the other end of the
wall) does.

One function per change kind (see :mod:`dynrl_cli.world.schedule`):

- ``extend`` and ``retract`` (whose first part is the same ramp): the first episode of the
  ramp whose wall gives a path that differs. Obstacles only grow along the ramp, so the
  path length never decreases and a bisection over the ramp's episodes finds it.
- ``abrupt``: the change start, if the final wall's path differs.
- ``goal``: the change start, if the path to the moved goal area differs.
- ``none``: no closure.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from dynrl_cli.world.geometry import shortest_path_length
from dynrl_cli.world.layout import Layout
from dynrl_cli.world.schedule import KIND_ABRUPT, KIND_EXTEND, KIND_GOAL, KIND_RETRACT, KINDS

RES = 0.5  # mm, grid spacing of the shortest paths used here
COARSE = 2.5  # mm, the grid that only guesses where the closure is (see _offset)
REL_TOL = 0.03  # a path differs when its length changes by more than 3 %


def differs(before: float, after: float) -> bool:
    """Whether two shortest-path lengths differ beyond the grid's error (``REL_TOL``)."""
    if np.isinf(before) or np.isinf(after):
        return bool(np.isinf(before) != np.isinf(after))
    return abs(after - before) > REL_TOL * min(before, after)


@functools.lru_cache(maxsize=64)
def _length(layout_json: str, progress: float, radius: float, goal_moved: bool, res: float = RES) -> float:
    lay = Layout.model_validate_json(layout_json)
    if goal_moved:
        if lay.goal_after is None:
            raise ValueError("change kind 'goal' needs the layout's goal_after")
        lay = lay.model_copy(update={"goal": lay.goal_after})
    return shortest_path_length(lay, progress, radius, res)


def path_length(layout: Layout, progress: float, radius: float, goal_moved: bool = False) -> float:
    """Shortest path (mm) of the disc's centre from the start to the goal area, at wall
    ``progress``, to the moved goal when ``goal_moved``; cached."""
    return _length(layout.model_dump_json(), float(progress), float(radius), goal_moved)


@functools.lru_cache(maxsize=64)
def _offset(layout_json: str, kind: int, duration: int, radius: float) -> int | None:
    before = _length(layout_json, 0.0, radius, False)
    if kind == KIND_GOAL:
        return 0 if differs(before, _length(layout_json, 0.0, radius, True)) else None
    if kind == KIND_ABRUPT or (kind in (KIND_EXTEND, KIND_RETRACT) and duration <= 0):
        return 0 if differs(before, _length(layout_json, 1.0, radius, False)) else None
    if kind not in (KIND_EXTEND, KIND_RETRACT):
        return None

    def changed(k: int, res: float = RES) -> bool:  # the wall of episode start + k, progress k / duration
        ref = before if res == RES else _length(layout_json, 0.0, radius, False, res)
        return differs(ref, _length(layout_json, k / duration, radius, False, res))

    if not changed(duration):
        return None
    # changed(k) is monotone in k (the wall only grows, so paths only lengthen): the answer
    # is the first k with changed(k). A bisection on a 5x coarser grid (25x fewer cells)
    # guesses it; the fine grid then checks the guess and its neighbour, and bisects
    # between the bounds they give. Any probe order finds the same first k of a monotone
    # predicate, so the answer is the plain bisection's, with 2-4 fine paths instead of 8.
    lo, hi = 0, duration  # changed(lo) is False (the initial wall), changed(hi) is True
    guess = _bisect(lambda k: changed(k, COARSE), 0, duration)
    if 0 < guess < duration:
        if changed(guess):
            hi = guess
            if guess - 1 > lo and not changed(guess - 1):
                lo = guess - 1
        else:
            lo = guess
            if guess + 1 < hi and changed(guess + 1):
                hi = guess + 1
    return _bisect(changed, lo, hi)


def _bisect(changed: Callable[[int], bool], lo: int, hi: int) -> int:
    """The first k in lo+1..hi with ``changed(k)``, by bisection: ``changed`` monotone,
    taken as False at ``lo`` and True at ``hi``."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if changed(mid):
            hi = mid
        else:
            lo = mid
    return hi


def closure_offset(layout: Layout, kind: str, duration: int, radius: float) -> int | None:
    """Episodes from the change start (t_ES) to the first episode whose shortest path
    differs from the pre-change one; ``None`` when the change never alters it.

    Raises:
        ValueError: an unknown ``kind``.
    """
    if kind not in KINDS:
        raise ValueError(f"change kind must be one of {sorted(KINDS)}, got {kind!r}")
    return _offset(layout.model_dump_json(), KINDS[kind], int(duration), float(radius))


def closure_episode(layout: Layout, kind: str, start: int, duration: int,
                    radius: float) -> int | None:
    """The closure episode: ``start`` plus :func:`closure_offset` (``None`` if none)."""
    off = closure_offset(layout, kind, duration, radius)
    return None if off is None else int(start) + off

"""The disc pressed into gaps, wedges and corners: it never ends a move more than
``collision_slop`` inside a wall, never passes a gap narrower than its diameter, and does
pass a wider one."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dynrl_cli.world.geometry import min_distance_to_walls, segment_segment_distance
from dynrl_cli.world.layout import ChangingWall, GoalArea, Layout
from dynrl_cli.world.physics import BatchPhysics

R = 25.0
SLOP = 0.01
TOL = SLOP + 1e-7
W = H = 500.0


def _room(wall: tuple[float, float, float, float],
          extra: list[tuple[tuple[float, float], tuple[float, float]]] | None = None) -> Layout:
    """A 500 mm room whose changing wall is ``wall`` (fixed end first, free end second)."""
    return Layout(start=(250.0, 50.0), goal=GoalArea(x_min=0, y_min=450, x_max=50, y_max=500),
                  walls=extra or [],
                  changing_wall=ChangingWall(fixed_end=(wall[0], wall[1]), free_end=(wall[2], wall[3]),
                                             final_free_end=(wall[2], wall[3])))


def _clip_to_room(ex: float, ey: float, phi: float) -> tuple[float, float]:
    """Where the ray from (ex, ey) in direction ``phi`` leaves the room."""
    c, s = math.cos(phi), math.sin(phi)
    ts = [t for t in ((0.0 - ex) / c if c < 0 else (W - ex) / c if c > 0 else math.inf,
                      (0.0 - ey) / s if s < 0 else (H - ey) / s if s > 0 else math.inf) if t > 0]
    t = min(ts)
    return ex + t * c, ey + t * s


def _push(lay: Layout, start: tuple[float, float], headings: list[float]
          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Moves of 25 mm along ``headings`` from ``start``; asserts the wall invariants after
    each move and returns the (from, to) pairs."""
    segs = np.vstack([lay.fixed_segments(), lay.changing_segment(0.0)[None, :]])
    assume(min_distance_to_walls(start[0], start[1], segs) >= R)
    phys = BatchPhysics(lay, 1, R, collision_slop=SLOP)
    phys.set_changing_wall(0, lay.changing_segment(0.0))
    phys.reset_slot(0, start)
    pos = np.array([start], dtype=float)
    out = []
    for th in headings:
        new = phys.move(pos, np.array([[25.0 * math.cos(th), 25.0 * math.sin(th)]]))
        p, q = pos[0], new[0]
        assert min_distance_to_walls(q[0], q[1], segs) >= R - TOL, (p, q)
        assert not any(segment_segment_distance(p[0], p[1], q[0], q[1], *s) == 0.0 for s in segs)
        # a move is at most its 25 mm, plus the push-out of an overlap (at most the slop)
        # that the previous move was allowed to leave
        assert math.hypot(*(q - p)) <= 25.0 + SLOP, (p, q)
        out.append((p.copy(), q.copy()))
        pos = new
    return out


def _biased(target: float) -> st.SearchStrategy[list[float]]:
    """Headings mostly near ``target`` (radians), some anywhere."""
    near = st.floats(-0.9, 0.9).map(lambda e: target + e)
    return st.lists(st.one_of(near, near, near, st.floats(0.0, 2 * math.pi)),
                    min_size=20, max_size=80)


def _side(ex: float, ey: float, phi: float, p: np.ndarray) -> float:
    """Signed distance of ``p`` from the line through (ex, ey) in direction ``phi``."""
    return math.cos(phi) * (p[1] - ey) - math.sin(phi) * (p[0] - ex)


@settings(max_examples=300, deadline=None)
@given(st.floats(30.0, 2 * R - 0.5), st.floats(0.75 * math.pi, 1.25 * math.pi),
       st.floats(440.0, 475.0), st.floats(120.0, 200.0), _biased(math.radians(70)))
def test_disc_never_passes_a_gap_narrower_than_itself(gap: float, phi: float, x0: float,
                                                      y0: float, headings: list[float]) -> None:
    """The changing wall's free end ``gap`` mm from the right outer wall, the wall running
    from there at angle ``phi`` to the room's edge (horizontal: the paper room's wall at
    free end 500 - gap), the disc pushed up and to the right into the gap."""
    ex, ey = W - gap, 250.0
    fx, fy = _clip_to_room(ex, ey, phi)
    lay = _room((fx, fy, ex, ey))
    start_side = _side(ex, ey, phi, np.array([x0, y0]))
    assume(start_side > R)
    for _, q in _push(lay, (x0, y0), headings):
        # on the far side of the wall's line by more than a radius only through the gap
        assert _side(ex, ey, phi, q) > -R, (gap, q)


@settings(max_examples=60, deadline=None)
@given(st.floats(2 * R + 1.0, 80.0), st.floats(-0.05, 0.05))
def test_disc_passes_a_gap_wider_than_itself(gap: float, noise: float) -> None:
    ex = W - gap
    lay = _room((0.0, 250.0, ex, 250.0))
    moves = _push(lay, (ex + gap / 2, 175.0), [math.pi / 2 + noise] * 8)
    assert moves[-1][1][1] > 250.0 + R


@settings(max_examples=300, deadline=None)
@given(st.floats(100.0, 400.0), st.floats(150.0, 350.0), st.floats(0.0, 2 * math.pi),
       st.floats(math.radians(10), math.radians(170)), st.floats(0.0, 2 * R),
       st.lists(st.floats(-0.9, 0.9), min_size=10, max_size=60))
def test_wedges_where_a_wall_ends_near_another(ax: float, ay: float, theta: float, alpha: float,
                                               gap: float, noise: list[float]) -> None:
    """A fixed wall from (ax, ay) at angle ``theta`` and the changing wall ending ``gap``
    mm from its start at angle ``alpha`` to it: a wedge (touching walls when gap = 0, an
    end cap near a wall otherwise); the disc pushed into the wedge's mouth."""
    d1 = (math.cos(theta), math.sin(theta))
    n1 = (-d1[1], d1[0])
    a = (ax, ay)
    b = (ax + 150 * d1[0], ay + 150 * d1[1])
    e = (ax + gap * n1[0], ay + gap * n1[1])  # the changing wall's free end
    t2 = theta + alpha
    f = (e[0] + 150 * math.cos(t2), e[1] + 150 * math.sin(t2))
    pts = (a, b, e, f)
    assume(all(10.0 <= p[0] <= W - 10.0 and 10.0 <= p[1] <= H - 10.0 for p in pts))
    lay = _room((f[0], f[1], e[0], e[1]), extra=[(a, b)])
    # start on the bisector of the wedge, 90 mm out, and push toward the apex
    bis = theta + alpha / 2
    start = (ax + 90 * math.cos(bis), ay + 90 * math.sin(bis))
    assume(R <= start[0] <= W - R and R <= start[1] <= H - R)
    _push(lay, start, [bis + math.pi + z for z in noise])


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([(0, 0), (1, 0), (0, 1), (1, 1)]), st.floats(30.0, 120.0),
       st.floats(30.0, 120.0), st.lists(st.floats(-0.8, 0.8), min_size=10, max_size=40))
def test_room_corners(corner: tuple[int, int], dx: float, dy: float, noise: list[float]) -> None:
    cx, cy = corner[0] * W, corner[1] * H
    sx = cx + (dx if corner[0] == 0 else -dx)
    sy = cy + (dy if corner[1] == 0 else -dy)
    lay = _room((250.0, 250.0, 300.0, 250.0))
    toward = math.atan2(cy - sy, cx - sx)
    _push(lay, (sx, sy), [toward + z for z in noise])

"""The disc pressed into gaps, wedges and corners by Pymunk's queries: it never ends a move
inside a wall (nor within the skin), never passes a gap of 50 mm or less, does pass one of
50.001 mm, never moves further than asked, and the compiled move equals Pymunk's Python
API bit for bit on every move."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dynrl_cli.world.geometry import min_distance_to_walls, segment_segment_distance
from dynrl_cli.world.layout import DEFAULT_LAYOUT, ChangingWall, GoalArea, Layout, load_layout
from dynrl_cli.world.physics import SKIN_MM, ContactSpace, native_move

R = 25.0
W = H = 500.0
STEP = 25.0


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


class Mover:
    """One slot of a space: every move made by the compiled path and by Pymunk's Python
    API, asserted equal and checked against the wall invariants."""

    def __init__(self, lay: Layout, progress: float = 0.0, slots: int = 1, slot: int = 0) -> None:
        self.space = ContactSpace(lay, slots, R)
        seg = lay.changing_segment(progress)
        for b in range(slots):
            self.space.set_changing_wall(b, seg)
        self.segs = np.vstack([lay.fixed_segments(), seg[None, :]])
        self.h = self.space.handles
        self.fw = self.space.filter_word(slot)
        self.slot = slot

    def move(self, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
        sp = self.space
        got = native_move(self.h, sp.hits, sp.normals, sp.point_info, self.fw, R, x, y, dx, dy)
        assert got == sp.move(self.slot, x, y, dx, dy), (x, y, dx, dy)
        # never inside a wall, nor within half the skin; never longer than the step; the
        # centre's path never crosses a wall
        assert min_distance_to_walls(got[0], got[1], self.segs) >= R + 0.5 * SKIN_MM, (x, y, got)
        assert math.hypot(got[0] - x, got[1] - y) <= math.hypot(dx, dy) * (1 + 1e-12)
        assert not any(segment_segment_distance(x, y, got[0], got[1], *s) == 0.0 for s in self.segs)
        return got

    def clear(self, start: tuple[float, float]) -> bool:
        return bool(min_distance_to_walls(start[0], start[1], self.segs) >= R + SKIN_MM)

    def push(self, start: tuple[float, float], headings: list[float]) -> list[tuple[float, float]]:
        assert self.clear(start)
        x, y = start
        out = [start]
        for th in headings:
            x, y = self.move(x, y, STEP * math.cos(th), STEP * math.sin(th))
            out.append((x, y))
        return out


def _biased(target: float) -> st.SearchStrategy[list[float]]:
    """Headings mostly near ``target`` (radians), some anywhere."""
    near = st.floats(-0.9, 0.9).map(lambda e: target + e)
    return st.lists(st.one_of(near, near, near, st.floats(0.0, 2 * math.pi)), min_size=20, max_size=80)


def _side(ex: float, ey: float, phi: float, p: tuple[float, float]) -> float:
    """Signed distance of ``p`` from the line through (ex, ey) in direction ``phi``."""
    return math.cos(phi) * (p[1] - ey) - math.sin(phi) * (p[0] - ex)


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.floats(30.0, 2 * R - 0.001), st.floats(2 * R - 0.05, 2 * R), st.just(2 * R)),
       st.one_of(st.just(math.pi), st.floats(0.75 * math.pi, 1.25 * math.pi)),
       st.floats(440.0, 475.0), st.floats(120.0, 200.0), _biased(math.radians(70)))
def test_disc_never_passes_a_gap_of_its_diameter_or_less(gap: float, phi: float, x0: float,
                                                         y0: float, headings: list[float]) -> None:
    """The changing wall's free end ``gap`` mm (30 to 50.000) from the right outer wall, the
    wall running from there at angle ``phi`` to the room's edge (horizontal: the paper
    room's wall), the disc pushed up and to the right into the gap."""
    ex, ey = W - gap, 250.0
    fx, fy = _clip_to_room(ex, ey, phi)
    m = Mover(_room((fx, fy, ex, ey)))
    assume(_side(ex, ey, phi, (x0, y0)) > R and m.clear((x0, y0)))
    for q in m.push((x0, y0), headings):
        assert _side(ex, ey, phi, q) > -R, (gap, q)


@pytest.mark.parametrize("gap", [50.001, 50.01, 50.5, 60.0])
def test_disc_passes_a_gap_of_50_001_mm_or_more(gap: float) -> None:
    """Pushed up with the paper's heading noise, the disc gets through a gap of 50.001 mm
    (it slides along the end cap or the outer wall into the slot)."""
    ex = W - gap
    m = Mover(_room((0.0, 250.0, ex, 250.0)))
    rng = np.random.default_rng(0)
    passed = 0
    for _ in range(20):
        x, y = rng.uniform(ex + 5, 474.0), 180.0
        for _ in range(40):
            th = math.pi / 2 + 0.1 * rng.standard_normal()
            x, y = m.move(x, y, STEP * math.cos(th), STEP * math.sin(th))
        passed += y > 250.0 + R
    assert passed >= 10


def test_paper_room_closure_gap_is_never_passed() -> None:
    """The paper room at its closure (t_ES + 117: free end at x = 450.29, a 49.71 mm gap):
    a disc pushed up into the gap with the paper's heading noise, 200 times, never passes."""
    lay = load_layout(DEFAULT_LAYOUT)
    progress = 117 / 175
    seg = lay.changing_segment(progress)
    assert 49.5 < W - seg[2] < 50.0
    m = Mover(lay, progress)
    rng = np.random.default_rng(117)
    for _ in range(200):
        x, y = rng.uniform(430.0, 474.0), 150.0
        for _ in range(30):
            th = math.pi / 2 + 0.1 * rng.standard_normal()
            x, y = m.move(x, y, STEP * math.cos(th), STEP * math.sin(th))
            assert y < 250.0, (x, y)


@settings(max_examples=200, deadline=None)
@given(st.floats(100.0, 400.0), st.floats(150.0, 350.0), st.floats(0.0, 2 * math.pi),
       st.floats(math.radians(5), math.radians(175)), st.floats(0.0, 2 * R),
       st.lists(st.floats(-0.9, 0.9), min_size=10, max_size=60))
def test_wedges_where_a_wall_ends_near_another(ax: float, ay: float, theta: float, alpha: float,
                                               gap: float, noise: list[float]) -> None:
    """A fixed wall from (ax, ay) at angle ``theta`` and the changing wall ending ``gap``
    mm from its start at angle ``alpha`` (5 to 175 degrees) to it: a wedge (touching walls
    when gap = 0, an end cap near a wall otherwise); the disc pushed into the wedge's mouth."""
    d1 = (math.cos(theta), math.sin(theta))
    n1 = (-d1[1], d1[0])
    a = (ax, ay)
    b = (ax + 150 * d1[0], ay + 150 * d1[1])
    e = (ax + gap * n1[0], ay + gap * n1[1])  # the changing wall's free end
    t2 = theta + alpha
    f = (e[0] + 150 * math.cos(t2), e[1] + 150 * math.sin(t2))
    assume(all(10.0 <= p[0] <= W - 10.0 and 10.0 <= p[1] <= H - 10.0 for p in (a, b, e, f)))
    m = Mover(_room((f[0], f[1], e[0], e[1]), extra=[(a, b)]))
    bis = theta + alpha / 2  # start on the bisector, 90 mm out, pushed toward the apex
    start = (ax + 90 * math.cos(bis), ay + 90 * math.sin(bis))
    assume(R <= start[0] <= W - R and R <= start[1] <= H - R and m.clear(start))
    m.push(start, [bis + math.pi + z for z in noise])


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([(0, 0), (1, 0), (0, 1), (1, 1)]), st.floats(30.0, 120.0),
       st.floats(30.0, 120.0), st.lists(st.floats(-0.8, 0.8), min_size=10, max_size=40))
def test_room_corners(corner: tuple[int, int], dx: float, dy: float, noise: list[float]) -> None:
    cx, cy = corner[0] * W, corner[1] * H
    sx = cx + (dx if corner[0] == 0 else -dx)
    sy = cy + (dy if corner[1] == 0 else -dy)
    m = Mover(_room((250.0, 250.0, 300.0, 250.0)))
    toward = math.atan2(cy - sy, cx - sx)
    assume(m.clear((sx, sy)))
    path = m.push((sx, sy), [toward + z for z in noise])
    # pressed into the corner it ends there, SKIN_MM (to rounding) from both walls
    x, y = path[-1]
    assert min(abs(x - cx), abs(y - cy)) < R + 1.0


def test_a_wedge_stops_the_disc_and_it_stays() -> None:
    """Two walls meeting at 20 degrees: pushed along the bisector into the apex the disc
    comes to rest and stays put, exactly, move after move (the walls pinch: no jitter)."""
    apex = (300.0, 250.0)
    other = (apex[0] - 200 * math.cos(math.radians(20)), apex[1] - 200 * math.sin(math.radians(20)))
    lay = _room((apex[0] - 200.0, apex[1], *apex), extra=[(apex, other)])
    m = Mover(lay)
    bis = math.pi + math.radians(10)
    path = m.push((apex[0] + 150 * math.cos(bis), apex[1] + 150 * math.sin(bis)), [bis - math.pi] * 30)
    assert path[-1] == path[-2] == path[-5]
    assert math.hypot(path[-1][0] - apex[0], path[-1][1] - apex[1]) > R


def test_a_move_that_touches_nothing_ends_exactly_at_p_plus_d() -> None:
    m = Mover(load_layout(DEFAULT_LAYOUT))
    rng = np.random.default_rng(1)
    n = 0
    for _ in range(500):
        x, y, th = rng.uniform(60, 440), rng.uniform(60, 200), rng.uniform(0, 2 * math.pi)
        dx, dy = STEP * math.cos(th), STEP * math.sin(th)
        if min_distance_to_walls(x, y, m.segs) > R + STEP + 1e-3:
            assert m.move(x, y, dx, dy) == (x + dx, y + dy)
            n += 1
    assert n > 100


def test_blocked_move_slides_along_the_wall() -> None:
    m = Mover(load_layout(DEFAULT_LAYOUT))
    # from (400, 26) diagonally down-right: the floor stops y, x keeps its component
    x, y = m.move(400.0, 26.0, STEP * math.cos(-math.pi / 4), STEP * math.sin(-math.pi / 4))
    assert R + 0.5 * SKIN_MM <= y <= R + 2 * SKIN_MM
    assert x == pytest.approx(400.0 + 25 * math.cos(math.pi / 4) - 1.0 / math.sqrt(2) * 1.0, abs=0.8)
    assert x > 400.0 + 0.9 * 25 * math.cos(math.pi / 4)


def test_end_cap_from_within_the_segments_slab() -> None:
    """A disc beside a wall's end, within the radius of the wall's line but beyond its end,
    moving along the line into the end: Chipmunk's segment test alone misses this end
    cap; the end circles catch it, so the disc stops at the cap."""
    lay = _room((100.0, 250.0, 300.0, 250.0))
    m = Mover(lay)
    # centre 10 mm above the wall's line, 30 mm right of its free end, moving left
    for dy0 in (0.0, 5.0, 10.0, 20.0, 24.0):
        x, y = m.move(330.0, 250.0 + dy0, -STEP, 0.0)
        assert math.hypot(x - 300.0, y - 250.0) >= R + 0.5 * SKIN_MM
        assert x < 330.0  # it moved (slid along the cap or stopped at it)


def test_moving_away_inside_the_slab_is_not_a_contact() -> None:
    """Beyond the wall's end, within its line's slab, moving away from the line: Chipmunk
    reports a "hit" where the disc crosses the slab's edge; it is not approaching, so it is
    no contact and the move ends at p + d."""
    lay = _room((100.0, 250.0, 300.0, 250.0))
    m = Mover(lay)
    x0, y0 = 328.0, 240.0
    dx, dy = -STEP * math.cos(math.radians(60)), -STEP * math.sin(math.radians(60))
    assert m.move(x0, y0, dx, dy) == (x0 + dx, y0 + dy)


def test_a_slot_sees_only_its_own_changing_wall() -> None:
    lay = load_layout(DEFAULT_LAYOUT)
    sp = ContactSpace(lay, 3, R)
    sp.set_changing_wall(1, lay.changing_segment(1.0))  # slot 1: closed
    h = sp.handles
    for b, stopped in ((0, False), (1, True), (2, False)):
        x, y = 470.0, 200.0
        for _ in range(6):
            x, y = native_move(h, sp.hits, sp.normals, sp.point_info, sp.filter_word(b), R, x, y, 0.0, STEP)
        assert (y < 250.0) == stopped, b

"""Physics invariants: the agent never crosses or sinks into a wall; free moves are exact."""

from __future__ import annotations

import math

import numpy as np
from conftest import PAPER_LAYOUT
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dynrl_cli.experiment.engine import Engine, WorldSpec
from dynrl_cli.world.geometry import min_distance_to_walls, segment_segment_distance
from dynrl_cli.world.layout import load_layout
from dynrl_cli.world.motion import free_move, geometry_array, move_is_free
from dynrl_cli.world.physics import DEFAULT_SUBSTEPS, BatchPhysics

LAYOUT = load_layout(PAPER_LAYOUT)
R = 25.0
SLOP = 0.01
TOL = SLOP + 1e-7
SUB = DEFAULT_SUBSTEPS
FIXED = LAYOUT.fixed_segments()
_G = geometry_array(LAYOUT, 25.0, R, SUB)


def _segs(progress: float) -> np.ndarray:
    return np.vstack([FIXED, LAYOUT.changing_segment(progress)[None, :]])


def _crosses(a: np.ndarray, b: np.ndarray, segs: np.ndarray) -> bool:
    return any(segment_segment_distance(a[0], a[1], b[0], b[1], *s) == 0.0 for s in segs)


episode = st.tuples(
    st.floats(0.0, 1.0),  # wall progress during this episode
    st.lists(st.tuples(st.integers(0, 7), st.floats(-0.6, 0.6)), min_size=1, max_size=60),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(episode, min_size=1, max_size=4), st.integers(1, 4))
def test_agent_never_crosses_or_sinks_into_a_wall(episodes: list, n_slots: int) -> None:
    phys = BatchPhysics(LAYOUT, n_slots, R, SUB, SLOP)
    for prog, moves in episodes:
        # the wall changes between episodes, with the agent back at the start
        segs = _segs(prog)
        pos = np.tile(np.array(LAYOUT.start), (n_slots, 1))
        for b in range(n_slots):
            phys.set_changing_wall(b, segs[-1])
        for a, noise in moves:
            theta = a * math.pi / 4 + noise
            d = np.tile([25.0 * math.cos(theta), 25.0 * math.sin(theta)], (n_slots, 1))
            new = phys.move(pos, d)
            for b in range(n_slots):
                assert min_distance_to_walls(new[b, 0], new[b, 1], segs) >= R - TOL
                assert not _crosses(pos[b], new[b], segs)
                assert R - TOL <= new[b, 0] <= 500 - R + TOL
                assert R - TOL <= new[b, 1] <= 500 - R + TOL
                # a move never goes further than asked
                assert np.hypot(*(new[b] - pos[b])) <= 25.0 + 1e-9
            pos = new


@settings(max_examples=200, deadline=None)
@given(st.floats(R, 500 - R), st.floats(R, 500 - R), st.integers(0, 7), st.floats(-0.5, 0.5),
       st.floats(0.0, 1.0))
def test_free_moves_match_pymunk_bit_for_bit(x: float, y: float, a: int, noise: float,
                                             prog: float) -> None:
    segs = _segs(prog)
    assume(min_distance_to_walls(x, y, segs) >= R)
    theta = a * math.pi / 4 + noise
    dx, dy = 25.0 * math.cos(theta), 25.0 * math.sin(theta)
    assume(move_is_free(_G, FIXED, segs[-1], x, y, dx, dy))
    phys = BatchPhysics(LAYOUT, 1, R, SUB, SLOP)
    phys.set_changing_wall(0, segs[-1])
    phys.reset_slot(0, (x, y))
    got = phys.move(np.array([[x, y]]), np.array([[dx, dy]]))[0]
    # the engine's and the env's free-move integration is exactly Pymunk's
    assert (got[0], got[1]) == free_move(x, y, dx, dy, SUB)


def test_the_geometry_array_is_the_engines() -> None:
    assert np.array_equal(_G, Engine(WorldSpec(LAYOUT), n_slots=1).g)


def test_compiled_wall_move_equals_pymunks_api() -> None:
    # the engine moves a changing wall from compiled code (the two Chipmunk calls of
    # unsafe_set_endpoints and reindex_shape); it must leave Pymunk as the API does
    from dynrl_cli.world import physics

    if not physics._NATIVE_WALLS:  # pragma: no cover - other platforms move walls from Python
        assert BatchPhysics(LAYOUT, 2).wall_shapes.shape == (0,)
        return
    seg = LAYOUT.changing_segment(0.6)
    api, native = BatchPhysics(LAYOUT, 3, R, SUB, SLOP), BatchPhysics(LAYOUT, 3, R, SUB, SLOP)
    api.set_changing_wall(1, seg)
    h, *_ = native.native()
    physics.native_set_wall(h, int(native.wall_shapes[1]), *seg)
    for b in range(3):
        wa, wn = api._walls[b], native._walls[b]
        assert (tuple(wa.a), tuple(wa.b), wa.bb) == (tuple(wn.a), tuple(wn.b), wn.bb)
    assert tuple(native._walls[1].b) == (seg[2], seg[3]) != tuple(native._walls[0].b)
    # and an agent of slot 1 pushed at the moved wall stops on it alike
    pos = np.tile([440.0, 215.0], (3, 1))
    d = np.tile([0.0, 25.0], (3, 1))
    got_api, got_native = api.move(pos, d), native.move(pos, d)
    assert np.array_equal(got_api, got_native)
    assert got_native[1, 1] < 225.0 + TOL < got_native[0, 1]  # slot 0's wall did not move


def test_blocked_move_slides_along_the_wall() -> None:
    phys = BatchPhysics(LAYOUT, 1, R, SUB, SLOP)
    # at (450, 26) moving diagonally down-right: the floor stops y, x keeps its component
    pos = np.array([[400.0, 26.0]])
    d = np.array([[25 * math.cos(-math.pi / 4), 25 * math.sin(-math.pi / 4)]])
    new = phys.move(pos, d)[0]
    assert abs(new[1] - R) <= TOL
    assert new[0] > 400.0 + 0.9 * 25 * math.cos(math.pi / 4)


def test_trajectory_identical_alone_and_among_others() -> None:
    rng = np.random.default_rng(3)
    thetas = rng.integers(0, 8, 400) * math.pi / 4 + rng.normal(0, 0.3, 400)
    trajs = []
    for n in (1, 31):
        phys = BatchPhysics(LAYOUT, n, R, SUB, SLOP)
        pos = np.tile(np.array(LAYOUT.start), (n, 1))
        out = []
        other = np.random.default_rng(9)
        for t in thetas:
            d = 25.0 * np.stack([np.cos(other.uniform(0, 6.3, n)), np.sin(other.uniform(0, 6.3, n))], 1)
            d[0] = [25.0 * math.cos(t), 25.0 * math.sin(t)]
            pos = phys.move(pos, d)
            out.append(pos[0].copy())
        trajs.append(np.array(out))
    assert np.array_equal(trajs[0], trajs[1])


def test_fast_path_equals_public_pymunk_api() -> None:
    rng = np.random.default_rng(5)
    fast = BatchPhysics(LAYOUT, 31, R, SUB, SLOP, fast=True)
    slow = BatchPhysics(LAYOUT, 31, R, SUB, SLOP, fast=False)
    assert fast.fast and not slow.fast
    pa = np.tile(np.array(LAYOUT.start), (31, 1))
    pb = pa.copy()
    for i in range(1500):
        if i == 700:  # the wall moves and a slot gets a fresh body, on both
            for ph in (fast, slow):
                ph.set_changing_wall(3, LAYOUT.changing_segment(1.0))
                ph.reset_slot(5, LAYOUT.start)
            pa[5] = pb[5] = LAYOUT.start
        th = rng.integers(0, 8, 31) * math.pi / 4 + rng.normal(0, 0.3, 31)
        d = 25.0 * np.stack([np.cos(th), np.sin(th)], 1)
        pa, pb = fast.move(pa, d), slow.move(pb, d)
    assert np.array_equal(pa, pb)


def test_close_empties_the_space_and_dropped_spaces_free_cleanly() -> None:
    # Pymunk frees a space's shapes from a GC finaliser inside a Chipmunk iteration; a
    # collection during it once aborted the process. close() (run by __del__) empties the
    # space first, so many physics dropped in a row and collected free without a crash.
    import gc

    phys = BatchPhysics(LAYOUT, 3, R, SUB)
    for b in range(3):
        phys.reset_slot(b, (100.0 + 50 * b, 100.0))
    assert phys.space.shapes and phys.space.bodies
    phys.close()
    assert not phys.space.shapes and not phys.space.bodies
    phys.close()  # idempotent
    for _ in range(200):
        p = BatchPhysics(LAYOUT, 2, R, SUB)
        p.reset_slot(0, (100.0, 100.0))
        del p
    gc.collect()

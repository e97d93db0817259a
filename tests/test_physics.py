"""Physics invariants of the query-based contact: the agent never crosses or ends inside a
wall; the free-move shortcut, the compiled path and Pymunk's Python API agree bit for bit;
a slot's trajectory does not depend on its neighbours."""

from __future__ import annotations

import math

import numpy as np
from conftest import PAPER_LAYOUT
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dynrl_cli.experiment.engine import Engine, WorldSpec
from dynrl_cli.experiment.spec import make_spec
from dynrl_cli.world.geometry import min_distance_to_walls, segment_segment_distance
from dynrl_cli.world.layout import load_layout
from dynrl_cli.world.motion import geometry_array, move_is_free
from dynrl_cli.world.physics import SKIN_MM, ContactSpace, native_move, native_set_wall

LAYOUT = load_layout(PAPER_LAYOUT)
R = 25.0
FIXED = LAYOUT.fixed_segments()
_G = geometry_array(LAYOUT, 25.0, R)


def _segs(progress: float) -> np.ndarray:
    return np.vstack([FIXED, LAYOUT.changing_segment(progress)[None, :]])


def _crosses(a: tuple[float, float], b: tuple[float, float], segs: np.ndarray) -> bool:
    return any(segment_segment_distance(a[0], a[1], b[0], b[1], *s) == 0.0 for s in segs)


episode = st.tuples(
    st.floats(0.0, 1.0),  # wall progress during this episode
    st.lists(st.tuples(st.integers(0, 7), st.floats(-0.6, 0.6)), min_size=1, max_size=60),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(episode, min_size=1, max_size=4), st.integers(1, 4))
def test_agent_never_crosses_or_sinks_into_a_wall(episodes: list, n_slots: int) -> None:
    sp = ContactSpace(LAYOUT, n_slots, R)
    h = sp.handles
    for prog, moves in episodes:
        # the wall changes between episodes, with the agent back at the start
        segs = _segs(prog)
        for b in range(n_slots):
            sp.set_changing_wall(b, segs[-1])
        pos = [LAYOUT.start] * n_slots
        for a, noise in moves:
            theta = a * math.pi / 4 + noise
            dx, dy = 25.0 * math.cos(theta), 25.0 * math.sin(theta)
            for b in range(n_slots):
                x, y = pos[b]
                new = native_move(h, sp.hits, sp.normals, sp.point_info, sp.filter_word(b), R, x, y, dx, dy)
                assert new == sp.move(b, x, y, dx, dy)
                assert min_distance_to_walls(new[0], new[1], segs) >= R + 0.5 * SKIN_MM
                assert not _crosses(pos[b], new, segs)
                assert math.hypot(new[0] - x, new[1] - y) <= 25.0 * (1 + 1e-12)
                pos[b] = new


@settings(max_examples=300, deadline=None)
@given(st.floats(26.0, 474.0), st.floats(26.0, 474.0), st.floats(0.0, 2 * math.pi),
       st.floats(0.0, 1.0), st.integers(0, 30))
def test_compiled_move_equals_pymunks_python_api(x: float, y: float, th: float, prog: float,
                                                 slot: int) -> None:
    segs = _segs(prog)
    assume(min_distance_to_walls(x, y, segs) >= R + SKIN_MM)
    sp = ContactSpace(LAYOUT, 31, R)
    sp.set_changing_wall(slot, segs[-1])
    dx, dy = 25.0 * math.cos(th), 25.0 * math.sin(th)
    got = native_move(sp.handles, sp.hits, sp.normals, sp.point_info, sp.filter_word(slot), R, x, y, dx, dy)
    assert got == sp.move(slot, x, y, dx, dy)
    if move_is_free(_G, FIXED, segs[-1], x, y, dx, dy):  # the shortcut ends where the queries do
        assert got == (x + dx, y + dy)


def test_the_geometry_array_is_the_engines() -> None:
    assert np.array_equal(_G, Engine(WorldSpec(LAYOUT), n_slots=1).g)


def test_compiled_wall_move_equals_pymunks_api() -> None:
    # the engine moves a changing wall and its end circle from compiled code; it must leave
    # Pymunk as the Python API does, and only in its own slot
    seg = LAYOUT.changing_segment(0.6)
    api, native = ContactSpace(LAYOUT, 3, R), ContactSpace(LAYOUT, 3, R)
    api.set_changing_wall(1, seg)
    w = native.wall_shapes
    native_set_wall(native.handles, int(w[1, 0]), int(w[1, 1]), *seg)
    for b in range(3):
        (sa, ca), (sn, cn) = api._walls[b], native._walls[b]
        assert (tuple(sa.a), tuple(sa.b), sa.bb, tuple(ca.offset), ca.bb) == \
            (tuple(sn.a), tuple(sn.b), sn.bb, tuple(cn.offset), cn.bb)
    assert tuple(native._walls[1][0].b) == (seg[2], seg[3]) != tuple(native._walls[0][0].b)
    for b in range(3):  # an agent pushed up at the moved wall's end stops on it alike
        a = api.move(b, 440.0, 215.0, 0.0, 25.0)
        n = native_move(native.handles, native.hits, native.normals, native.point_info,
                        native.filter_word(b), R, 440.0, 215.0, 0.0, 25.0)
        assert a == n
        assert (n[1] < 225.0) == (b == 1)


def test_engine_trajectory_identical_alone_and_among_30_others() -> None:
    """A run's records are the same in a batch of one and in a full space of 31 slots
    (other runs with other seeds and change starts around it)."""
    mine = make_spec("mine", 7, {"episodes": 120, "change.start_episode": 20,
                                 "change.duration_episodes": 60})
    others = [make_spec(f"o{s}", s, {"episodes": 60 + s, "change.start_episode": s,
                                     "change.duration_episodes": 30}) for s in range(30)]
    alone = next(iter(Engine(WorldSpec(LAYOUT), n_slots=1).run([mine])))
    full = {r.spec.key: r for r in Engine(WorldSpec(LAYOUT), n_slots=31).run(others[:15] + [mine] + others[15:])}
    together = full["mine"]
    for f in ("steps", "detections", "wall_end_x", "entropy"):
        assert np.array_equal(getattr(alone, f), getattr(together, f), equal_nan=True), f


def test_the_outer_ring_of_cells_is_never_entered() -> None:
    """With exact contact the centre stays more than 25 mm from the outer walls, so the
    cells along them (the outer ring of the 20 x 20 grid) are never the agent's state."""
    from dynrl_cli.world.motion import cell_of

    sp = ContactSpace(LAYOUT, 1, R)
    rng = np.random.default_rng(4)
    x, y = LAYOUT.start
    seen = set()
    for _ in range(20_000):
        th = rng.uniform(0, 2 * math.pi)
        x, y = native_move(sp.handles, sp.hits, sp.normals, sp.point_info, sp.filter_word(0), R, x, y,
                           25 * math.cos(th), 25 * math.sin(th))
        seen.add(cell_of(_G, x, y))
    ring = {j * 20 + i for j in range(20) for i in range(20) if i in (0, 19) or j in (0, 19)}
    assert not seen & ring
    assert len(seen) > 200


def test_close_empties_the_space_and_dropped_spaces_free_cleanly() -> None:
    import gc

    sp = ContactSpace(LAYOUT, 3, R)
    assert sp.space.shapes
    sp.close()
    assert not sp.space.shapes
    sp.close()  # idempotent
    for _ in range(200):
        p = ContactSpace(LAYOUT, 2, R)
        del p
    gc.collect()

"""Closure: the first episode whose shortest path for the disc differs from the pre-change
one, from the geometry; the oracle resets in it; the runs' episodes agree with it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_LAYOUT

from dynrl_cli.experiment.engine import Engine, WorldSpec
from dynrl_cli.experiment.spec import make_spec
from dynrl_cli.world.closure import closure_episode, closure_offset, differs, path_length
from dynrl_cli.world.geometry import segment_segment_distance
from dynrl_cli.world.layout import load_layout
from dynrl_cli.world.schedule import progress

LAYOUT = load_layout(PAPER_LAYOUT)
R = 25.0
STEP = 25.0


def _gap(k: int, duration: int) -> float:
    """Distance between the changing wall at ramp episode k and the right outer wall."""
    seg = LAYOUT.changing_segment(k / duration)
    return segment_segment_distance(*seg, 500.0, 0.0, 500.0, 500.0)


@pytest.mark.parametrize("duration", [175, 20])
def test_extend_closure_is_where_the_gap_gets_narrower_than_the_disc(duration: int) -> None:
    off = closure_offset(LAYOUT, "extend", duration, R)
    assert off is not None and 0 < off <= duration
    # exact geometry, not the grid: the gap is open (>= the disc's diameter) the episode
    # before and closed in the closure episode
    assert _gap(off - 1, duration) >= 2 * R > _gap(off, duration)
    assert not differs(path_length(LAYOUT, 0.0, R), path_length(LAYOUT, (off - 1) / duration, R))
    assert path_length(LAYOUT, off / duration, R) > 2 * path_length(LAYOUT, 0.0, R)
    assert closure_episode(LAYOUT, "extend", 1500, duration, R) == 1500 + off
    assert closure_offset(LAYOUT, "retract", duration, R) == off


def test_closure_of_the_other_kinds() -> None:
    assert closure_offset(LAYOUT, "abrupt", 175, R) == 0
    assert closure_offset(LAYOUT, "goal", 175, R) == 0
    assert closure_offset(LAYOUT, "none", 175, R) is None
    # a change that does not alter the path: the wall moves only within the open room
    still = LAYOUT.model_copy(update={"changing_wall": LAYOUT.changing_wall.model_copy(
        update={"final_free_end": (360.0, 250.0)})})
    assert closure_offset(still, "extend", 175, R) is None
    assert closure_offset(still, "abrupt", 175, R) is None
    with pytest.raises(ValueError, match="change kind"):
        closure_offset(LAYOUT, "sideways", 175, R)


def _min_steps(length_mm: float) -> int:
    """Fewest 25 mm moves that cover a path of the grid length ``length_mm``: the grid's
    16-neighbourhood paths are at most about 2.6 % longer than the true ones (3 % and a
    grid step of slack here), and no move goes further than 25 mm."""
    return math.ceil((length_mm / 1.03 - 1.0) / STEP)


def test_no_episode_after_closure_is_shorter_than_the_new_shortest_path() -> None:
    # a fast-learning QL (low temperature, high learning rate) takes the right-hand route
    # before the change; the wall then closes the gap over 20 episodes. From closure on
    # every episode must take the long way round.
    start, dur, n_after = 80, 20, 25
    close = closure_episode(LAYOUT, "extend", start, dur, R)
    assert close is not None
    bound = _min_steps(path_length(LAYOUT, progress("extend", close, start, dur), R))
    before = _min_steps(path_length(LAYOUT, 0.0, R))
    assert bound > 2 * before
    specs = [make_spec(str(s), s, {"episodes": close + n_after, "agent.method": "QL",
                                   "change.kind": "extend", "change.start_episode": start,
                                   "change.duration_episodes": dur, "max_steps": 20_000,
                                   "agent.tau": 0.02, "agent.alpha": 0.5}) for s in range(4)]
    res = list(Engine(WorldSpec(LAYOUT), n_slots=4).run(specs))
    for r in res:
        assert (r.steps >= before).all()
        assert (r.steps[close:] >= bound).all(), (r.spec.key, r.steps[close - 5:].tolist())
    # the bound has teeth: before closure the learnt route is much shorter than it
    assert all((r.steps[start - 30:close] < bound).sum() >= 3 for r in res)


def test_oracle_at_closure_resets_in_the_closure_episode_for_every_kind() -> None:
    eng = Engine(WorldSpec(LAYOUT), n_slots=4)
    start, dur = 3, 20
    specs = [make_spec(k, 0, {"episodes": start + dur + 2, "detector.kind": "oracle",
                              "detector.oracle_at": "closure", "change.kind": k,
                              "change.start_episode": start, "change.duration_episodes": dur,
                              "max_steps": 3000})
             for k in ("extend", "abrupt", "retract", "goal")]
    res = {r.spec.key: r for r in eng.run(specs)}
    for k, r in res.items():
        close = closure_episode(LAYOUT, k, start, dur, R)
        assert close is not None
        n = int(eng.affected_mask(k).sum())
        assert n > 0
        want = np.zeros(len(r.detections), dtype=np.int64)
        want[close] = n
        assert r.detections.tolist() == want.tolist(), k
    assert closure_episode(LAYOUT, "extend", start, dur, R) > start
    # no closure, no reset
    none = make_spec("n", 0, {"episodes": 6, "detector.kind": "oracle", "detector.oracle_at": "closure",
                              "change.kind": "none", "change.start_episode": 2, "max_steps": 3000})
    assert next(iter(eng.run([none]))).detections.sum() == 0


@pytest.mark.parametrize("layout_file", ["paper.yaml", "two_walls.yaml", "corridors.yaml", "narrow_left.yaml"])
def test_the_shortest_path_search_stopping_at_the_start_equals_the_whole_field(layout_file: str) -> None:
    """The A* search that stops once the start is settled gives exactly the length that
    the whole distance field (Dijkstra over every free point) gives, open or closed."""
    from pathlib import Path

    from dynrl_cli.world.geometry import distance_field, shortest_path_length

    lay = load_layout(Path(PAPER_LAYOUT).parent / layout_file)
    for p in (0.0, 0.5, 0.8, 1.0):
        dist, res = distance_field(lay, p, R, 2.5)
        sx, sy = lay.start
        i, j = int(sx / res), int(sy / res)
        want = min(dist[a, b] + float(np.hypot((a + 0.5) * res - sx, (b + 0.5) * res - sy))
                   for a in (i - 1, i, i + 1) for b in (j - 1, j, j + 1))
        assert shortest_path_length(lay, p, R, 2.5) == want, (layout_file, p)


@pytest.mark.parametrize("layout_file", ["paper.yaml", "two_walls.yaml", "corridors.yaml", "narrow_left.yaml"])
def test_goal_reachable_is_the_shortest_paths_finiteness(layout_file: str) -> None:
    """The layout check's flood fill says reachable exactly when the shortest path is
    finite: the paper room's wall closes it off at its end, so both answers occur."""
    from pathlib import Path

    from dynrl_cli.world.geometry import goal_reachable, shortest_path_length

    lay = load_layout(Path(PAPER_LAYOUT).parent / layout_file)
    seen = set()
    for p in np.linspace(0.0, 1.0, 21):
        for radius in (R, 40.0, 60.0):
            finite = bool(np.isfinite(shortest_path_length(lay, float(p), radius, 2.5)))
            assert goal_reachable(lay, float(p), radius, 2.5) == finite, (layout_file, p, radius)
            seen.add(finite)
    if layout_file == "paper.yaml":
        assert seen == {True, False}


@pytest.mark.parametrize("layout_file", ["paper.yaml", "two_walls.yaml", "corridors.yaml", "narrow_left.yaml"])
def test_the_numpy_free_mask_is_the_compiled_one(layout_file: str) -> None:
    from pathlib import Path

    from dynrl_cli.world.geometry import _free_mask, free_mask_numpy

    lay = load_layout(Path(PAPER_LAYOUT).parent / layout_file)
    w, h = lay.room.width, lay.room.height
    for p in (0.0, 0.37, 1.0):
        segs = np.vstack([lay.fixed_segments(), lay.changing_segment(p)[None, :]])
        for res, radius in ((2.5, R), (0.5, R), (2.5, 41.3)):
            nx, ny = int(round(w / res)), int(round(h / res))
            want = _free_mask(nx, ny, res, w, h, segs, radius)
            got = free_mask_numpy(nx, ny, res, w, h, segs, radius)
            assert got.dtype == want.dtype and np.array_equal(got, want), (layout_file, p, res)
    # a zero-length segment (a point wall) takes the other branch
    pt = np.array([[250.0, 250.0, 250.0, 250.0]])
    assert np.array_equal(_free_mask(200, 200, 2.5, w, h, pt, R),
                          free_mask_numpy(200, 200, 2.5, w, h, pt, R))


@pytest.mark.parametrize(("room", "duration", "radius"), [("paper", 175, 25.0), ("two_walls", 30, 25.0),
                                                         ("narrow_left", 30, 15.0)])
def test_the_guided_closure_search_finds_the_plain_bisection_s_episode(room: str, duration: int,
                                                                       radius: float) -> None:
    """The coarse-grid guess only orders the fine probes: the closure offset is the first
    episode a plain bisection on the fine grid finds."""
    from dynrl_cli.world import closure
    from dynrl_cli.world.layout import DEFAULT_LAYOUT, load_layout

    rooms = Path(__file__).resolve().parents[1] / "configs" / "layouts"
    lay = load_layout(DEFAULT_LAYOUT if room == "paper" else rooms / f"{room}.yaml")
    js = lay.model_dump_json()
    before = closure._length(js, 0.0, radius, False)

    def changed(k: int) -> bool:
        return closure.differs(before, closure._length(js, k / duration, radius, False))

    if not changed(duration):
        want = None
    else:
        lo, hi = 0, duration
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if changed(mid) else (mid, hi)
        want = hi
    assert closure.closure_offset(lay, "extend", duration, radius) == want

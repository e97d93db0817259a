"""Pymunk contact resolution for a batch of agents: the only module that imports pymunk.

One :class:`pymunk.Space` holds the room's fixed walls (shared), one changing wall per
slot, and one agent disc per slot. Shape filters make each agent collide only with the
shared walls and its own changing wall, never with other agents or their walls, so a
slot's trajectory is the same whether it is alone or among 30 others.

A move of displacement ``d`` is ``substeps`` Pymunk steps of ``dt = 1`` at velocity
``d / substeps``, then one *settle* step at zero velocity that lets the solver push
the disc out of any remaining overlap. Friction and elasticity are 0: a blocked move
stops or slides along the wall. With ``collision_bias = 0`` the solver corrects the
whole overlap beyond ``collision_slop`` in one step, so a disc never ends a move
more than ``collision_slop`` mm inside a wall.

Positions and velocities cross into Pymunk for the whole batch at once through
:mod:`pymunk.batch`.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as pb

from dynrl_cli.world.layout import Layout

try:  # pymunk's own cffi handles: skip the Python wrappers on the hot path
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib

    _FAST = all(hasattr(_lib, n) for n in (
        "cpSpaceStep", "cpSpaceEachBody", "pmSpaceBodySetIteratorFuncBatched",
        "pmSpaceBodyGetIteratorFuncBatched"))
except ImportError:  # pragma: no cover - a pymunk without them takes the public API
    _FAST = False

MAX_SLOTS = 31  # 32 shape-filter categories: one for the shared walls, one per slot
_SHARED = 1
_ALL = 0xFFFFFFFF


class BatchPhysics:
    """Pymunk space for up to 31 independent agents in copies of one room.

    Args:
        layout: the room.
        n_slots: number of agents (1..31).
        radius: agent radius in mm.
        substeps: Pymunk steps per move (>= 1); 2 keeps a 25 mm move from tunnelling
            through a zero-thickness wall.
        collision_slop: allowed overlap in mm (Pymunk's ``collision_slop``).
    """

    def __init__(self, layout: Layout, n_slots: int, radius: float = 25.0,
                 substeps: int = 2, collision_slop: float = 0.01, fast: bool = True) -> None:
        if not 1 <= n_slots <= MAX_SLOTS:
            raise ValueError(f"n_slots must be in 1..{MAX_SLOTS}, got {n_slots}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.layout = layout
        self.n_slots = n_slots
        self.radius = float(radius)
        self.substeps = int(substeps)
        space = pymunk.Space(threaded=False)
        space.gravity = (0.0, 0.0)
        space.damping = 1.0
        space.collision_slop = float(collision_slop)
        space.collision_bias = 0.0
        space.iterations = 10
        self.space = space
        static = space.static_body
        for x1, y1, x2, y2 in layout.fixed_segments():
            seg = pymunk.Segment(static, (x1, y1), (x2, y2), 0.0)
            self._wall_props(seg, pymunk.ShapeFilter(categories=_SHARED, mask=_ALL))
            space.add(seg)
        self._walls: list[pymunk.Segment] = []
        seg0 = layout.changing_segment(0.0)
        for b in range(n_slots):
            cat = 1 << (b + 1)
            seg = pymunk.Segment(static, (seg0[0], seg0[1]), (seg0[2], seg0[3]), 0.0)
            self._wall_props(seg, pymunk.ShapeFilter(categories=cat, mask=cat))
            space.add(seg)
            self._walls.append(seg)
        self._order: np.ndarray | None = None
        self._bodies: list[pymunk.Body | None] = [None] * n_slots
        self._shapes: list[pymunk.Circle | None] = [None] * n_slots
        for b in range(n_slots):
            self.reset_slot(b, self.park_position(b))
        self._fields_pv = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
        self._fields_v = pb.BodyFields.VELOCITY
        self._fields_p = pb.BodyFields.POSITION
        self._out = pb.Buffer()
        self._got = np.zeros((0, 2))
        self._got_key: tuple[int, int] | None = None
        self.fast = bool(fast and _FAST)

    @staticmethod
    def _wall_props(seg: pymunk.Segment, flt: pymunk.ShapeFilter) -> None:
        seg.elasticity = 0.0
        seg.friction = 0.0
        seg.filter = flt

    def park_position(self, b: int) -> tuple[float, float]:
        """A place far outside the room where an idle slot's agent touches nothing."""
        return (-10_000.0 - 200.0 * b, -10_000.0)

    def reset_slot(self, b: int, position: tuple[float, float]) -> None:
        """Give slot ``b`` a fresh agent body at ``position``.

        A new body and shape, not a moved one: Pymunk keeps contact history (cached
        arbiters, bias velocity) per body, and a new run must not inherit it.
        """
        old_b, old_s = self._bodies[b], self._shapes[b]
        if old_b is not None and old_s is not None:
            self.space.remove(old_b, old_s)
        body = pymunk.Body(1.0, float("inf"))
        body.position = position
        shape = pymunk.Circle(body, self.radius)
        shape.elasticity = 0.0
        shape.friction = 0.0
        cat = 1 << (b + 1)
        shape.filter = pymunk.ShapeFilter(categories=cat, mask=_SHARED | cat)
        self.space.add(body, shape)
        self._bodies[b] = body
        self._shapes[b] = shape
        self._order = None

    def set_changing_wall(self, b: int, seg: np.ndarray) -> None:
        """Move slot ``b``'s changing wall to ``seg`` = (x1, y1, x2, y2)."""
        shape = self._walls[b]
        shape.unsafe_set_endpoints((float(seg[0]), float(seg[1])), (float(seg[2]), float(seg[3])))
        self.space.reindex_shape(shape)

    def _refresh(self) -> None:
        """Map slots to rows of Pymunk's native body order and build the move buffers.

        The iteration also visits the static body that holds the walls; its row stays
        zero. Called lazily after bodies were added or removed.
        """
        buf = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buf)
        ids = list(memoryview(buf.int_buf()).cast("P"))
        row_of = {i: r for r, i in enumerate(ids)}
        self._rows = np.array([row_of[body.id] for body in self._bodies if body is not None],
                              dtype=np.int64)
        n_rows = len(ids)
        self._pv = np.zeros((n_rows, 4))
        self._zero_v = np.zeros((n_rows, 2))
        self._buf_pv = pb.Buffer()
        self._buf_pv.set_float_buf(self._pv)
        self._buf_v = pb.Buffer()
        self._buf_v.set_float_buf(self._zero_v)
        if self.fast:
            self._c_space = self.space._space
            self._c_set = _ffi.addressof(_lib, "pmSpaceBodySetIteratorFuncBatched")
            self._c_get = _ffi.addressof(_lib, "pmSpaceBodyGetIteratorFuncBatched")
            self._c_data = []
            for flds, b in ((self._fields_pv, self._buf_pv), (self._fields_v, self._buf_v),
                            (self._fields_p, self._out)):
                d = _ffi.new("pmBatchedData *")
                d.fields = flds.value
                d.floatArray = b._float_arr
                d.intArray = b._int_arr
                self._c_data.append(d)
        self._order = self._rows

    @property
    def rows(self) -> np.ndarray:
        """Row of each slot in :attr:`pv` and in what :meth:`step_rows` returns, (n_slots,)."""
        if self._order is None:
            self._refresh()
        return self._rows

    @property
    def pv(self) -> np.ndarray:
        """The move buffer, (rows, 4): x, y and velocity x, y (= displacement / substeps)
        of each body; fill it, then call :meth:`step_rows`. Park idle slots far away."""
        if self._order is None:
            self._refresh()
        return self._pv

    def step_rows(self) -> np.ndarray:
        """One move of every body from :attr:`pv`; return the new positions, (rows, 2).

        The returned array is a view that the next call overwrites.
        """
        if self._order is None:
            self._refresh()
        if self.fast:
            self._step_fast()
        else:
            pb.set_space_bodies(self.space, self._fields_pv, self._buf_pv)
            for _ in range(self.substeps):
                self.space.step(1.0)
            pb.set_space_bodies(self.space, self._fields_v, self._buf_v)
            self.space.step(1.0)
            self._out.clear()
            pb.get_space_bodies(self.space, self._fields_p, self._out)
        arr = self._out._float_arr
        key = (int(_ffi.cast("uintptr_t", arr.arr)), arr.num) if self.fast else None
        if key is None or key != self._got_key:
            # a view of Pymunk's output array, re-made only when the array moved or resized
            self._got = np.frombuffer(self._out.float_buf(), dtype=np.float64).reshape(-1, 2)
            self._got_key = key
        return self._got

    def _step_fast(self) -> None:
        """The same calls as the public path, without the per-call Python wrappers:
        pymunk.batch's iterators on reused structs, and cpSpaceStep directly (this space
        has no callbacks or deferred removals)."""
        sp = self._c_space
        d_pv, d_v, d_p = self._c_data
        step = _lib.cpSpaceStep
        each = _lib.cpSpaceEachBody
        fa = d_pv.floatArray
        n = fa.num
        fa.num = 0
        each(sp, self._c_set, d_pv)
        fa.num = n
        if self.space._bodies_to_check:
            self.space.step(1.0)  # the public step: it validates newly added bodies
        else:
            step(sp, 1.0)
        for _ in range(self.substeps - 1):
            step(sp, 1.0)
        fv = d_v.floatArray
        n = fv.num
        fv.num = 0
        each(sp, self._c_set, d_v)
        fv.num = n
        step(sp, 1.0)
        d_p.floatArray.num = 0
        each(sp, self._c_get, d_p)

    def move(self, pos: np.ndarray, disp: np.ndarray) -> np.ndarray:
        """Move every slot's agent from ``pos`` by ``disp`` (both (n_slots, 2), mm).

        Slots that should stay put pass a zero displacement. Returns the new positions
        as a new (n_slots, 2) array.
        """
        rows = self.rows
        pv = self._pv
        pv[rows, 0:2] = pos
        pv[rows, 2:4] = disp / self.substeps
        return self.step_rows()[rows].copy()

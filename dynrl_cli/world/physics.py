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
                 substeps: int = 2, collision_slop: float = 0.01) -> None:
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
        self._bodies: list[pymunk.Body | None] = [None] * n_slots
        self._shapes: list[pymunk.Circle | None] = [None] * n_slots
        for b in range(n_slots):
            self.reset_slot(b, self.park_position(b))
        self._fields_pv = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
        self._fields_v = pb.BodyFields.VELOCITY
        self._fields_p = pb.BodyFields.POSITION
        self._out = pb.Buffer()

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
        self._order: np.ndarray | None = None

    def set_changing_wall(self, b: int, seg: np.ndarray) -> None:
        """Move slot ``b``'s changing wall to ``seg`` = (x1, y1, x2, y2)."""
        shape = self._walls[b]
        shape.unsafe_set_endpoints((float(seg[0]), float(seg[1])), (float(seg[2]), float(seg[3])))
        self.space.reindex_shape(shape)

    def _slot_order(self) -> np.ndarray:
        """Slot index of each body in Pymunk's native iteration order.

        The iteration also visits the static body, which holds the walls; its rows are
        given slot ``n_slots``, an extra row of zeros in the move buffers.
        """
        if self._order is None:
            buf = pb.Buffer()
            pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buf)
            ids = list(memoryview(buf.int_buf()).cast("P"))
            by_id = {body.id: b for b, body in enumerate(self._bodies) if body is not None}
            self._order = np.array([by_id.get(i, self.n_slots) for i in ids], dtype=np.int64)
            rows = len(ids)
            self._pv = np.zeros((rows, 4))
            self._zero_v = np.zeros((rows, 2))
            self._buf_pv = pb.Buffer()
            self._buf_pv.set_float_buf(self._pv)
            self._buf_v = pb.Buffer()
            self._buf_v.set_float_buf(self._zero_v)
            self._pos_ext = np.zeros((self.n_slots + 1, 2))
            self._disp_ext = np.zeros((self.n_slots + 1, 2))
            self._dynamic_rows = self._order < self.n_slots
        return self._order

    def move(self, pos: np.ndarray, disp: np.ndarray) -> np.ndarray:
        """Move every slot's agent from ``pos`` by ``disp`` (both (n_slots, 2), mm).

        Slots that should stay put pass a zero displacement. Returns the new positions
        as a new (n_slots, 2) array.
        """
        order = self._slot_order()
        n = self.substeps
        pe, de = self._pos_ext, self._disp_ext
        pe[: self.n_slots] = pos
        de[: self.n_slots] = disp
        pv = self._pv
        pv[:, 0:2] = pe[order]
        pv[:, 2:4] = de[order] / n
        pb.set_space_bodies(self.space, self._fields_pv, self._buf_pv)
        step = self.space.step
        for _ in range(n):
            step(1.0)
        pb.set_space_bodies(self.space, self._fields_v, self._buf_v)
        step(1.0)
        out = self._out
        out.clear()
        pb.get_space_bodies(self.space, self._fields_p, out)
        got = np.frombuffer(out.float_buf(), dtype=np.float64).reshape(-1, 2)
        res = np.empty_like(pos)
        dyn = self._dynamic_rows
        res[order[dyn]] = got[dyn]
        return res

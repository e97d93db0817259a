"""Pymunk contact resolution for a batch of agents: the only module that imports pymunk.

One :class:`pymunk.Space` holds the room's fixed walls (shared), one changing wall per
slot, and one agent disc per slot. Shape filters make each agent collide only with the
shared walls and its own changing wall, never with other agents or their walls, so a
slot's trajectory is the same whether it is alone or among 30 others.

A move of displacement ``d`` is one *pre-solve* step, ``substeps`` Pymunk steps of
``dt = 1`` at velocity ``d / substeps``, then ``SETTLE_STEPS`` *settle* steps at zero
velocity that let the solver push the disc out of any remaining overlap. Friction and
elasticity are 0: a blocked move stops or slides along the wall. With
``collision_bias = 0`` the solver corrects the whole overlap beyond ``collision_slop`` in
one step.

Why each piece (measured, see ``docs/assumptions.md``): Chipmunk integrates positions
*before* it detects contacts, so a step whose velocity was set from outside moves the disc
unconstrained. The pre-solve step therefore starts each move at zero velocity with a
*force* of ``d / substeps`` (mass 1, ``dt`` 1): its position update is a no-op, then it
finds the contacts at the start position and Chipmunk's velocity update turns the force
into the move's velocity, which the solver constrains by those contacts before the disc
moves at all. A contact that begins during the move is found one sub-step late, so the
disc can sink up to ``d / substeps`` into a wall; with a long sub-step that is enough, in
a wedge or a gap narrower than the disc, to cross the ridge between the two contacts and
be pushed out on the far side (a 50 mm disc passed a 45 mm gap with 2 sub-steps). Short
sub-steps (the default 20, 1.25 mm each) keep that overlap below the ridge. Two contacts
whose normals nearly oppose make Chipmunk's iterative (Gauss-Seidel) solver converge
slowly, so ``SOLVER_ITERATIONS`` is raised from 10 to 50, and each settle step applies the
correction the one before computed, so after ``SETTLE_STEPS`` a move ends with at most
``collision_slop`` of overlap (300 iterations and 2 settle steps do the same, 3.5 times
slower).

A move that touches no wall is exactly ``substeps`` additions of ``d / substeps`` (the
pre-solve and settle steps add zero), which the engine computes without Pymunk.

Positions and velocities cross into Pymunk for the whole batch at once through
:mod:`pymunk.batch`. The engine's compiled loop can also make that round itself
(:func:`native_round`): it calls the same Chipmunk functions, through their addresses,
on the same buffers, so a run never returns to Python between Pymunk rounds.
"""

from __future__ import annotations

import contextlib
import platform
import sys
from typing import Any

import numba as nb
import numpy as np
import pymunk
import pymunk.batch as pb
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from dynrl_cli.world.layout import Layout

try:  # pymunk's own cffi handles: skip the Python wrappers on the hot path
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib

    _FAST = all(hasattr(_lib, n) for n in (
        "cpSpaceStep", "cpSpaceEachBody", "pmSpaceBodySetIteratorFuncBatched",
        "pmSpaceBodyGetIteratorFuncBatched", "cpSegmentShapeSetEndpoints",
        "cpSpaceReindexShape"))
    if _FAST:
        # what the compiled round relies on: the C signatures it calls and the layout of
        # pymunk's float array {int num, max; double *arr}
        _fa = dict(_ffi.typeof("pmFloatArray").fields)
        _FAST = (_ffi.typeof(_lib.cpSpaceStep).cname == "void(*)(struct cpSpace *, double)"
                 and _ffi.typeof(_lib.cpSpaceEachBody).cname
                 == "void(*)(struct cpSpace *, void(*)(struct cpBody *, void *), void *)"
                 and _ffi.typeof(_lib.cpSegmentShapeSetEndpoints).cname
                 == "void(*)(struct cpShape *, struct cpVect, struct cpVect)"
                 and _ffi.typeof(_lib.cpSpaceReindexShape).cname
                 == "void(*)(struct cpSpace *, struct cpShape *)"
                 and _ffi.sizeof("cpVect") == 16 and _ffi.sizeof("cpFloat") == 8
                 and _ffi.sizeof("pmFloatArray") == 16 and _fa["num"].offset == 0
                 and _ffi.sizeof(_fa["num"].type) == 4 and _fa["arr"].offset == 8)
except ImportError:  # pragma: no cover - a pymunk without them takes the public API
    _FAST = False
# native_set_wall passes a cpVect (two doubles) by value as two double arguments: right for
# the System V (x86-64) and AArch64 calling conventions, not for Windows x64 (by reference);
# elsewhere the engine moves the walls from Python
_NATIVE_WALLS = _FAST and sys.platform != "win32" and platform.machine().lower() in (
    "x86_64", "amd64", "aarch64", "arm64")

# rows of the handle array of :meth:`BatchPhysics.native`: the addresses native_round calls
(H_SPACE, H_STEP, H_EACH, H_SET, H_GET, H_D_PV, H_D_V, H_D_P, H_N_PV, H_N_V, H_SUBSTEPS,
 H_OUT, H_SETTLE, H_SET_ENDS, H_REINDEX) = range(15)
N_H = 15

_OUT_SPARE = 8
SOLVER_ITERATIONS = 50  # Chipmunk's default 10 lets a disc creep through a near-diameter gap
SETTLE_STEPS = 4  # zero-velocity steps after the sub-steps: they finish what 50 iterations leave
# (BatchPhysics.settle_steps, read by native_round from the handle array, so a study of the
# settings needs no recompilation; docs/assumptions.md has the grid that chose these three)
DEFAULT_SUBSTEPS = 20  # 1.25 mm per sub-step for the paper's 25 mm move
MAX_SLOTS = 31  # 32 shape-filter categories: one for the shared walls, one per slot
_SHARED = 1
_ALL = 0xFFFFFFFF


class BatchPhysics:
    """Pymunk space for up to 31 independent agents in copies of one room.

    Args:
        layout: the room.
        n_slots: number of agents (1..31).
        radius: agent radius in mm.
        substeps: Pymunk steps per move (>= 1); a contact that starts during a move can
            sink the disc up to ``step / substeps`` into a wall before it is found.
        collision_slop: allowed overlap in mm (Pymunk's ``collision_slop``).
    """

    def __init__(self, layout: Layout, n_slots: int, radius: float = 25.0,
                 substeps: int = DEFAULT_SUBSTEPS, collision_slop: float = 0.01, fast: bool = True) -> None:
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
        space.iterations = SOLVER_ITERATIONS
        self.settle_steps = SETTLE_STEPS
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
        self._fields_pv = pb.BodyFields.POSITION | pb.BodyFields.FORCE
        self._fields_v = pb.BodyFields.VELOCITY
        self._fields_p = pb.BodyFields.POSITION
        self._out = pb.Buffer()
        self._out_arr = np.zeros(0)
        self.fast = bool(fast and _FAST)

    @staticmethod
    def _wall_props(seg: pymunk.Segment, flt: pymunk.ShapeFilter) -> None:
        seg.elasticity = 0.0
        seg.friction = 0.0
        seg.filter = flt

    def close(self) -> None:
        """Take every shape and body out of the space now (idempotent).

        Pymunk frees a space from a garbage-collector finaliser that removes its shapes
        inside a Chipmunk iteration; a collection that runs during that iteration and
        frees one of the space's bodies removes a shape from the locked space, and
        Chipmunk aborts the process (seen in the property tests). An emptied space has
        nothing left to remove, so :meth:`__del__` empties it first.
        """
        space = self.__dict__.get("space")
        if space is None or not (space.shapes or space.bodies):
            return
        space.remove(*space.shapes, *space.bodies)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # never raise from a finaliser
            self.close()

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
        # Space.step checks each new body's mass and moment once; this one has mass 1 and
        # infinite moment, valid by construction, so both fast paths call cpSpaceStep directly
        self.space._bodies_to_check.discard(body)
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
        zero. The move buffer ``pv`` is set as positions and forces (see the module
        docstring: the pre-solve step turns the force into the velocity). Called lazily
        after bodies were added or removed.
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
        # the output buffer is ours too: Pymunk pushes x, y of every body into it in
        # place. Its push reallocates when fewer than 3 free slots are left, so the array
        # has 8 spare ones; with a fixed body set it then never moves, and its view stays
        # valid for the compiled round.
        self._out_arr = np.zeros(2 * n_rows + _OUT_SPARE)
        self._out = pb.Buffer()
        self._out.set_float_buf(self._out_arr)
        self._got = self._out_arr[: 2 * n_rows].reshape(-1, 2)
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
            self._handles = np.array([
                int(_ffi.cast("uintptr_t", self._c_space)),
                int(_ffi.cast("uintptr_t", _ffi.addressof(_lib, "cpSpaceStep"))),
                int(_ffi.cast("uintptr_t", _ffi.addressof(_lib, "cpSpaceEachBody"))),
                int(_ffi.cast("uintptr_t", self._c_set)),
                int(_ffi.cast("uintptr_t", self._c_get)),
                *(int(_ffi.cast("uintptr_t", d)) for d in self._c_data),
                self._c_data[0].floatArray.num, self._c_data[1].floatArray.num,
                self.substeps, self._out_arr.ctypes.data, self.settle_steps,
                int(_ffi.cast("uintptr_t", _ffi.addressof(_lib, "cpSegmentShapeSetEndpoints"))),
                int(_ffi.cast("uintptr_t", _ffi.addressof(_lib, "cpSpaceReindexShape")))],
                dtype=np.int64)
            # each slot's changing wall (a cpShape *), for native_set_wall
            self._wall_shapes = np.array([int(_ffi.cast("uintptr_t", w._shape))
                                          for w in self._walls], dtype=np.int64)
            # each batch array's struct {int num, max; double *arr} as an int32 view: num
            # is the element count (a cursor while setting), arr the data pointer
            self._nums = [np.frombuffer(_ffi.buffer(d.floatArray, 16), dtype=np.int32)
                          for d in self._c_data]
        self._order = self._rows

    @property
    def rows(self) -> np.ndarray:
        """Row of each slot in :attr:`pv` and in what :meth:`step_rows` returns, (n_slots,)."""
        if self._order is None:
            self._refresh()
        return self._rows

    @property
    def pv(self) -> np.ndarray:
        """The move buffer, (rows, 4): x, y and the sub-step velocity x, y
        (= displacement / substeps, given to Pymunk as the pre-solve step's force) of
        each body; fill it, then call :meth:`step_rows`. Park idle slots far away."""
        if self._order is None:
            self._refresh()
        return self._pv

    def native(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What :func:`native_round` needs: the handle array (``H_*`` rows), the three
        ``num`` fields it resets, and the array Pymunk writes the new positions into,
        (rows, 2). Valid until a slot's body is replaced (:meth:`reset_slot`)."""
        if not self.fast:
            raise RuntimeError("native rounds need pymunk's cffi batch functions")
        if self._order is None:
            self._refresh()
        n_pv, n_v, n_p = self._nums
        return self._handles, n_pv, n_v, n_p, self._got

    @property
    def wall_shapes(self) -> np.ndarray:
        """Each slot's changing wall as a ``cpShape *`` address, (n_slots,), for
        :func:`native_set_wall` (the walls live as long as the space); empty where the
        walls cannot be moved from compiled code (then Python moves them)."""
        if not (self.fast and _NATIVE_WALLS):
            return np.zeros(0, dtype=np.int64)
        if self._order is None:
            self._refresh()
        return self._wall_shapes

    def step_rows(self) -> np.ndarray:
        """One move of every body from :attr:`pv`; return the new positions, (rows, 2).

        The returned array is a view that the next call overwrites.
        """
        if self._order is None:
            self._refresh()
        if self.fast:
            # the compiled round, called from Python: the same Chipmunk calls as the public
            # path below, without its per-call wrappers (this space has no callbacks or
            # deferred removals)
            h, n_pv, n_v, n_p, _ = self.native()
            if not native_round(h, n_pv, n_v, n_p):
                raise RuntimeError("Pymunk moved its output buffer")
        else:
            pb.set_space_bodies(self.space, self._fields_v, self._buf_v)
            pb.set_space_bodies(self.space, self._fields_pv, self._buf_pv)
            self.space.step(1.0)  # pre-solve: contacts at the start constrain the move
            for _ in range(self.substeps):
                self.space.step(1.0)
            pb.set_space_bodies(self.space, self._fields_v, self._buf_v)
            for _ in range(self.settle_steps):
                self.space.step(1.0)
            self._out.clear()
            pb.get_space_bodies(self.space, self._fields_p, self._out)
        return self._got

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


_VOIDP = ir.IntType(8).as_pointer()


def _c_step_typer(typingctx, fn, space, dt):  # type: ignore[no-untyped-def]
    """Call ``void cpSpaceStep(cpSpace *, cpFloat)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, dt_ = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, ir.DoubleType()])
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [builder.inttoptr(sp, _VOIDP), dt_])
        return context.get_dummy_value()

    return sig, codegen


_c_step: Any = intrinsic(_c_step_typer)


def _c_each_typer(typingctx, fn, space, func, data):  # type: ignore[no-untyped-def]
    """Call ``void cpSpaceEachBody(cpSpace *, cpSpaceBodyIteratorFunc, void *)`` at ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, fn_, d = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _VOIDP, _VOIDP])
        builder.call(builder.inttoptr(f, fnty.as_pointer()),
                     [builder.inttoptr(sp, _VOIDP), builder.inttoptr(fn_, _VOIDP),
                      builder.inttoptr(d, _VOIDP)])
        return context.get_dummy_value()

    return sig, codegen


_c_each: Any = intrinsic(_c_each_typer)


def _c_set_ends_typer(typingctx, fn, shape, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Call ``void cpSegmentShapeSetEndpoints(cpShape *, cpVect a, cpVect b)`` at ``fn``.

    A ``cpVect`` is a struct of two doubles, passed by value: in the C calling conventions
    of x86-64 (System V) and AArch64 its two doubles go in two floating-point registers,
    as two double arguments would, which is how a C compiler lowers such a call too."""
    sig = types.void(types.int64, types.int64, types.float64, types.float64, types.float64,
                     types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sh, a, b, c, d = args
        dbl = ir.DoubleType()
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, dbl, dbl, dbl, dbl])
        builder.call(builder.inttoptr(f, fnty.as_pointer()),
                     [builder.inttoptr(sh, _VOIDP), a, b, c, d])
        return context.get_dummy_value()

    return sig, codegen


_c_set_ends: Any = intrinsic(_c_set_ends_typer)


def _c_reindex_typer(typingctx, fn, space, shape):  # type: ignore[no-untyped-def]
    """Call ``void cpSpaceReindexShape(cpSpace *, cpShape *)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, sh = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _VOIDP])
        builder.call(builder.inttoptr(f, fnty.as_pointer()),
                     [builder.inttoptr(sp, _VOIDP), builder.inttoptr(sh, _VOIDP)])
        return context.get_dummy_value()

    return sig, codegen


_c_reindex: Any = intrinsic(_c_reindex_typer)


@nb.njit(cache=True)
def native_set_wall(h: np.ndarray, shape: int, x1: float, y1: float, x2: float,
                    y2: float) -> None:
    """:meth:`BatchPhysics.set_changing_wall` from compiled code: the same two Chipmunk
    calls (set the segment's end points, reindex the shape), through their addresses in
    the handle array; ``shape`` is the slot's entry of :attr:`BatchPhysics.wall_shapes`."""
    _c_set_ends(h[H_SET_ENDS], shape, x1, y1, x2, y2)
    _c_reindex(h[H_REINDEX], h[H_SPACE], shape)


@nb.njit(cache=True)
def native_round(h: np.ndarray, n_pv: np.ndarray, n_v: np.ndarray, n_p: np.ndarray) -> bool:
    """:meth:`BatchPhysics.step_rows` from compiled code: the same Chipmunk calls on the
    same buffers (zero the velocities, set positions and forces from ``pv``, the
    pre-solve step, ``substeps`` steps, zero the velocities, the settle steps, read the
    positions), with no Python in between.

    Returns False if Pymunk moved the output array (it never should: see ``_OUT_SPARE``),
    so the caller can stop instead of reading freed memory."""
    sp = h[H_SPACE]
    n_v[0] = 0
    _c_each(h[H_EACH], sp, h[H_SET], h[H_D_V])
    n_v[0] = h[H_N_V]
    n_pv[0] = 0
    _c_each(h[H_EACH], sp, h[H_SET], h[H_D_PV])
    n_pv[0] = h[H_N_PV]
    _c_step(h[H_STEP], sp, 1.0)
    for _ in range(h[H_SUBSTEPS]):
        _c_step(h[H_STEP], sp, 1.0)
    n_v[0] = 0
    _c_each(h[H_EACH], sp, h[H_SET], h[H_D_V])
    n_v[0] = h[H_N_V]
    for _ in range(h[H_SETTLE]):
        _c_step(h[H_STEP], sp, 1.0)
    n_p[0] = 0
    _c_each(h[H_EACH], sp, h[H_GET], h[H_D_P])
    addr = (np.int64(n_p[3]) << 32) | (np.int64(n_p[2]) & 0xFFFFFFFF)
    return addr == h[H_OUT]

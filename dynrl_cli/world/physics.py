"""Exact contact from Pymunk's collision queries: the only module that imports pymunk.

The walls live in one :class:`pymunk.Space` as static segments of zero thickness, with a
zero-radius circle at every wall end (see *End caps* below). There are no bodies and no
solver: a move is decided by Pymunk's *queries* alone, as a kinematic character
controller's "collide and slide" is.

A move of the disc (radius ``r``) from ``p`` by ``d``, in at most :data:`MAX_LEGS` legs:

1. Cast the disc along the remaining displacement (``cpSpaceSegmentQuery`` with radius
   ``r``: every shape the swept disc touches, with the fraction ``alpha`` of the way
   and the contact normal). Only *approaching* hits (normal against the motion) are
   contacts; the earliest ``alpha`` among them is the leg's contact, and every
   approaching hit at that same ``alpha`` is one of its walls (a corner met square on).
2. No contact: the disc moves the whole remaining way; the move is over.
3. Otherwise the disc moves to the contact, backed off along the motion so that it ends
   :data:`SKIN_MM` short of the wall (never behind its start), and the rest of the
   displacement is projected onto the *tangent cone* of every wall touched in this move:
   the walls' half-planes ``v . n >= 0``. In the plane that is the rest itself, its
   projection onto one wall's line, or nothing when two walls pinch (a wedge, or a gap
   narrower than the disc): the disc stops.
4. At the end, one ``cpSpacePointQueryNearest`` check: if any wall is nearer than
   ``r + SKIN_MM / 2`` the whole move is undone (the disc stays where it was). It never
   triggers in the tests; it makes "never inside a wall" hold by construction.

So the centre stays at least ``r + SKIN_MM / 2`` from every wall: a gap of ``2 r`` or
less is never passed, a gap of ``2 r + 1e-3`` mm can be; a move touching nothing ends
exactly at ``p + d``; the path never exceeds ``|d|``. A move is a pure function of the
position, the displacement and the walls (no contact cache, no history): a slot's
trajectory is the same alone or beside 30 others, and the compiled path
(:func:`native_move`, calling Chipmunk's functions by address from numba) gives the same
bits as the Python one (:meth:`ContactSpace.move`, Pymunk's public API), since both run
the leg arithmetic of :func:`_leg` (the Python path its ``py_func``).

*End caps.* Chipmunk's fat-segment query tests a segment's round end only when the
swept line misses the segment's span, so a disc that starts within ``r`` of a segment's
line but beyond its end can miss the end (about 4 % of such casts). A zero-radius circle
at every wall end makes the cast exact; it also reports a "hit" where a disc inside the
slab of a segment's line moves away from it, which step 1 ignores (not approaching).
Pymunk >= 7.4 is needed: before it, Chipmunk's tree ignored the query radius when it
pruned (upstream Chipmunk2D issue 138).

*Slots.* Up to :data:`MAX_SLOTS` agents share one space: the fixed walls (and their end
circles) are shared, and each slot has its own changing wall and free-end circle behind a
shape filter, so a slot's queries see only the shared walls and its own changing wall.
"""

from __future__ import annotations

import contextlib
import math
import platform
import sys
from typing import Any

import numba as nb
import numpy as np
import pymunk
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from dynrl_cli.world.layout import Layout

#: Distance (mm) a contact leaves between the disc and the wall it stopped at.
SKIN_MM = 1e-6
#: Casts per move: a slide along one wall, then along a second, and so on.
MAX_LEGS = 4
#: Hits one cast can report (the paper room's casts report at most 4).
MAX_HITS = 64
#: Walls one move can touch (the tangent cone's half-planes).
MAX_NORMALS = 8
MAX_SLOTS = 31  # 32 shape-filter categories: one for the shared walls, one per slot
_SHARED = 1
_ALL = 0xFFFFFFFF

try:  # pymunk's own cffi handles, for the compiled path
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib

    _SIGS = {
        "cpSpaceSegmentQuery": "void(*)(struct cpSpace *, struct cpVect, struct cpVect, double, "
                               "struct cpShapeFilter, void(*)(struct cpShape *, struct cpVect, "
                               "struct cpVect, double, void *), void *)",
        "cpSpacePointQueryNearest": "struct cpShape *(*)(struct cpSpace *, struct cpVect, double, "
                                    "struct cpShapeFilter, struct cpPointQueryInfo *)",
        "cpSegmentShapeSetEndpoints": "void(*)(struct cpShape *, struct cpVect, struct cpVect)",
        "cpCircleShapeSetOffset": "void(*)(struct cpShape *, struct cpVect)",
        "cpSpaceReindexShape": "void(*)(struct cpSpace *, struct cpShape *)",
    }
    _flt = [(k, v.offset, _ffi.sizeof(v.type)) for k, v in _ffi.typeof("cpShapeFilter").fields]
    _pqi = [(k, v.offset) for k, v in _ffi.typeof("cpPointQueryInfo").fields]
    _NATIVE = (all(hasattr(_lib, n) and _ffi.typeof(getattr(_lib, n)).cname == s for n, s in _SIGS.items())
               and _ffi.sizeof("cpVect") == 16 and _ffi.sizeof("cpFloat") == 8
               and _flt == [("group", 0, 8), ("categories", 8, 4), ("mask", 12, 4)]
               and _pqi == [("shape", 0), ("point", 8), ("distance", 24), ("gradient", 32)])
except ImportError:  # pragma: no cover - a pymunk without its cffi module
    _NATIVE = False
# The compiled path passes each struct argument by value as its fields: a cpVect (two
# doubles) as two doubles and a cpShapeFilter (8 + 4 + 4 bytes) as two 64-bit integers, as
# the System V x86-64 and AArch64 calling conventions pass them; not Windows x64's.
NATIVE = _NATIVE and sys.platform != "win32" and platform.machine().lower() in (
    "x86_64", "amd64", "aarch64", "arm64")

# rows of the handle array of ContactSpace.handles: what native_move calls
H_SPACE, H_SEGQ, H_PTQ, H_SET_ENDS, H_SET_OFFSET, H_REINDEX, H_COLLECT = range(7)
N_H = 7


# --------------------------------------------------------------------------- the leg


@nb.njit(cache=True)
def _project(rx: float, ry: float, nrm: np.ndarray, k: int) -> tuple[float, float]:
    """(rx, ry) projected onto the cone {v : v . n_i >= 0, i < k} of the ``k`` unit normals
    ``nrm[:k]``: itself if inside; else its projection onto one normal's line that the
    others allow (the nearest such); else zero (the walls pinch)."""
    inside = True
    for i in range(k):
        if rx * nrm[i, 0] + ry * nrm[i, 1] < 0.0:
            inside = False
    if inside:
        return rx, ry
    tol = -1e-12 * math.sqrt(rx * rx + ry * ry)
    best = -1.0
    bx = 0.0
    by = 0.0
    for i in range(k):
        dn = rx * nrm[i, 0] + ry * nrm[i, 1]
        if dn >= 0.0:
            continue
        wx = rx - dn * nrm[i, 0]
        wy = ry - dn * nrm[i, 1]
        ok = True
        for j in range(k):
            if j != i and wx * nrm[j, 0] + wy * nrm[j, 1] < tol:
                ok = False
        if ok and (best < 0.0 or dn * dn < best):
            best = dn * dn
            bx = wx
            by = wy
    return bx, by


@nb.njit(cache=True)
def _leg(hits: np.ndarray, px: float, py: float, rx: float, ry: float, nrm: np.ndarray,
         k: int) -> tuple[float, float, float, float, int, bool]:
    """One leg of a move, given the cast's hits: ``hits[0]`` their number, then
    (alpha, normal x, normal y) per hit from ``hits[1]`` on.

    Returns (x, y, rest x, rest y, walls touched so far, done): the position after the
    leg, what is left to move, and whether the move is over (nothing was hit, the walls
    pinch, or too many hits or walls to follow: the disc stops)."""
    n = int(hits[0])
    if n > MAX_HITS or (rx == 0.0 and ry == 0.0):
        return px, py, 0.0, 0.0, k, True
    a_min = 2.0
    for i in range(n):
        o = 1 + 3 * i
        if rx * hits[o + 1] + ry * hits[o + 2] < 0.0 and hits[o] < a_min:
            a_min = hits[o]
    if a_min > 1.0:  # no approaching hit: the whole way
        return px + rx, py + ry, 0.0, 0.0, k, True
    length = math.sqrt(rx * rx + ry * ry)
    # every approaching hit at a_min is a wall of this leg; the smallest approach cosine
    # among them sets the back-off: SKIN_MM / cosine along the motion leaves at least
    # SKIN_MM between the disc and each of them
    cmin = 1.0
    for i in range(n):
        o = 1 + 3 * i
        dn = rx * hits[o + 1] + ry * hits[o + 2]
        if dn < 0.0 and hits[o] == a_min:
            if k >= nrm.shape[0]:
                return px, py, 0.0, 0.0, k, True
            nrm[k, 0] = hits[o + 1]
            nrm[k, 1] = hits[o + 2]
            k += 1
            c = -dn / length
            if c < cmin:
                cmin = c
    t = a_min - SKIN_MM / (length * cmin)
    if t > 0.0:
        px = px + t * rx
        py = py + t * ry
    else:
        t = 0.0
    s = 1.0 - t
    qx, qy = _project(s * rx, s * ry, nrm, k)
    return px, py, qx, qy, k, qx == 0.0 and qy == 0.0


# ------------------------------------------------------------------ compiled Chipmunk calls

_VOIDP = ir.IntType(8).as_pointer()
_I64 = ir.IntType(64)
_DBL = ir.DoubleType()


def _c_segq_typer(typingctx, fn, space, sx, sy, ex, ey, r, group, catmask, cb, data):  # type: ignore[no-untyped-def]
    """Call ``cpSpaceSegmentQuery(space, start, end, radius, filter, func, data)`` at ``fn``."""
    sig = types.void(types.int64, types.int64, types.float64, types.float64, types.float64,
                     types.float64, types.float64, types.int64, types.int64, types.int64,
                     types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, a, b, c, d, rr, g0, g1, cbk, dat = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _DBL, _DBL, _DBL, _DBL, _DBL, _I64, _I64,
                                               _VOIDP, _VOIDP])
        builder.call(builder.inttoptr(f, fnty.as_pointer()),
                     [builder.inttoptr(sp, _VOIDP), a, b, c, d, rr, g0, g1,
                      builder.inttoptr(cbk, _VOIDP), builder.inttoptr(dat, _VOIDP)])
        return context.get_dummy_value()

    return sig, codegen


_c_segq: Any = intrinsic(_c_segq_typer)


def _c_ptq_typer(typingctx, fn, space, x, y, dmax, group, catmask, out):  # type: ignore[no-untyped-def]
    """Call ``cpSpacePointQueryNearest(space, point, maxDistance, filter, out)`` at ``fn``;
    returns the shape found (0: none)."""
    sig = types.int64(types.int64, types.int64, types.float64, types.float64, types.float64,
                      types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, a, b, dm, g0, g1, o = args
        fnty = ir.FunctionType(_VOIDP, [_VOIDP, _DBL, _DBL, _DBL, _I64, _I64, _VOIDP])
        res = builder.call(builder.inttoptr(f, fnty.as_pointer()),
                           [builder.inttoptr(sp, _VOIDP), a, b, dm, g0, g1, builder.inttoptr(o, _VOIDP)])
        return builder.ptrtoint(res, _I64)

    return sig, codegen


_c_ptq: Any = intrinsic(_c_ptq_typer)


def _c_set_ends_typer(typingctx, fn, shape, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Call ``cpSegmentShapeSetEndpoints(shape, a, b)`` at ``fn``."""
    sig = types.void(types.int64, types.int64, types.float64, types.float64, types.float64,
                     types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sh, a, b, c, d = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _DBL, _DBL, _DBL, _DBL])
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [builder.inttoptr(sh, _VOIDP), a, b, c, d])
        return context.get_dummy_value()

    return sig, codegen


_c_set_ends: Any = intrinsic(_c_set_ends_typer)


def _c_set_offset_typer(typingctx, fn, shape, x, y):  # type: ignore[no-untyped-def]
    """Call ``cpCircleShapeSetOffset(shape, offset)`` at ``fn``."""
    sig = types.void(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sh, a, b = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _DBL, _DBL])
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [builder.inttoptr(sh, _VOIDP), a, b])
        return context.get_dummy_value()

    return sig, codegen


_c_set_offset: Any = intrinsic(_c_set_offset_typer)


def _c_reindex_typer(typingctx, fn, space, shape):  # type: ignore[no-untyped-def]
    """Call ``cpSpaceReindexShape(space, shape)`` at ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        f, sp, sh = args
        fnty = ir.FunctionType(ir.VoidType(), [_VOIDP, _VOIDP])
        builder.call(builder.inttoptr(f, fnty.as_pointer()),
                     [builder.inttoptr(sp, _VOIDP), builder.inttoptr(sh, _VOIDP)])
        return context.get_dummy_value()

    return sig, codegen


_c_reindex: Any = intrinsic(_c_reindex_typer)


@nb.cfunc(types.void(types.voidptr, types.float64, types.float64, types.float64, types.float64,
                     types.float64, types.voidptr), cache=True)
def _collect(shape, px, py, nx, ny, alpha, data):  # type: ignore[no-untyped-def]
    """The segment query's callback: append (alpha, normal) to the hit buffer ``data``
    (``[count, alpha, nx, ny, alpha, ...]``); beyond MAX_HITS only the count grows."""
    buf = nb.carray(data, (1 + 3 * MAX_HITS,), dtype=np.float64)
    k = int(buf[0])
    if k < MAX_HITS:
        buf[1 + 3 * k] = alpha
        buf[2 + 3 * k] = nx
        buf[3 + 3 * k] = ny
    buf[0] = k + 1


@nb.njit(cache=True)
def native_move(h: np.ndarray, hits: np.ndarray, nrm: np.ndarray, pq: np.ndarray, catmask: int,
                radius: float, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
    """:meth:`ContactSpace.move` from compiled code: the same queries through Chipmunk's
    functions (addresses in the handle array ``h``), the same leg arithmetic; returns the
    new position. ``hits``, ``nrm`` and ``pq`` are the space's scratch buffers,
    ``catmask`` the slot's filter word (:meth:`ContactSpace.filter_word`)."""
    px = x
    py = y
    rx = dx
    ry = dy
    k = 0
    for _ in range(MAX_LEGS):
        hits[0] = 0.0
        _c_segq(h[H_SEGQ], h[H_SPACE], px, py, px + rx, py + ry, radius, 0, catmask,
                h[H_COLLECT], hits.ctypes.data)
        px, py, rx, ry, k, done = _leg(hits, px, py, rx, ry, nrm, k)
        if done:
            break
    if px == x and py == y:
        return x, y
    if _c_ptq(h[H_PTQ], h[H_SPACE], px, py, radius + 0.5 * SKIN_MM, 0, catmask,
              pq.ctypes.data) != 0:
        return x, y
    return px, py


@nb.njit(cache=True)
def native_set_wall(h: np.ndarray, seg: int, cap: int, x1: float, y1: float, x2: float,
                    y2: float) -> None:
    """:meth:`ContactSpace.set_changing_wall` from compiled code: the segment's ends, the
    free-end circle's place, and both reindexed (``seg``, ``cap``: the slot's row of
    :attr:`ContactSpace.wall_shapes`)."""
    _c_set_ends(h[H_SET_ENDS], seg, x1, y1, x2, y2)
    _c_set_offset(h[H_SET_OFFSET], cap, x2, y2)
    _c_reindex(h[H_REINDEX], h[H_SPACE], seg)
    _c_reindex(h[H_REINDEX], h[H_SPACE], cap)


# ------------------------------------------------------------------------- the space


class ContactSpace:
    """The walls of one room for up to 31 agents (slots), and their moves.

    Args:
        layout: the room.
        n_slots: number of agents (1..31), each with its own changing wall.
        radius: agent radius in mm.
    """

    def __init__(self, layout: Layout, n_slots: int = 1, radius: float = 25.0) -> None:
        if not 1 <= n_slots <= MAX_SLOTS:
            raise ValueError(f"n_slots must be in 1..{MAX_SLOTS}, got {n_slots}")
        self.layout = layout
        self.n_slots = n_slots
        self.radius = float(radius)
        space = pymunk.Space(threaded=False)
        self.space = space
        static = space.static_body
        shared = pymunk.ShapeFilter(categories=_SHARED, mask=_ALL)
        ends: dict[tuple[float, float], None] = {}
        for x1, y1, x2, y2 in layout.fixed_segments().tolist():
            space.add(self._shape(pymunk.Segment(static, (x1, y1), (x2, y2), 0.0), shared))
            ends[(x1, y1)] = ends[(x2, y2)] = None
        x1, y1, x2, y2 = layout.changing_segment(0.0).tolist()
        ends[(x1, y1)] = None  # the changing wall's fixed end: shared
        for e in ends:
            space.add(self._shape(pymunk.Circle(static, 0.0, e), shared))
        self._walls: list[tuple[pymunk.Segment, pymunk.Circle]] = []
        self.filters: list[pymunk.ShapeFilter] = []
        for b in range(n_slots):
            cat = 1 << (b + 1)
            own = pymunk.ShapeFilter(categories=cat, mask=cat)
            seg = self._shape(pymunk.Segment(static, (x1, y1), (x2, y2), 0.0), own)
            cap = self._shape(pymunk.Circle(static, 0.0, (x2, y2)), own)
            space.add(seg, cap)
            self._walls.append((seg, cap))
            self.filters.append(pymunk.ShapeFilter(categories=cat, mask=_SHARED | cat))
        # scratch buffers of the compiled path: the hits of a cast, the walls of a move,
        # a point query's answer (a cpPointQueryInfo: 6 doubles)
        self.hits = np.zeros(1 + 3 * MAX_HITS)
        self.normals = np.zeros((MAX_NORMALS, 2))
        self.point_info = np.zeros(6)

    @staticmethod
    def _shape(shape: Any, flt: pymunk.ShapeFilter) -> Any:
        shape.filter = flt
        return shape

    def close(self) -> None:
        """Take every shape out of the space now (idempotent). Pymunk frees a space from a
        garbage-collector finaliser; an emptied space has nothing left to free in it."""
        space = self.__dict__.get("space")
        if space is not None and space.shapes:
            space.remove(*space.shapes)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # never raise from a finaliser
            self.close()

    def filter_word(self, b: int) -> int:
        """Slot ``b``'s shape filter's categories and mask as one 64-bit integer (the
        second half of a cpShapeFilter, as the compiled calls pass it)."""
        f = self.filters[b]
        word = int(f.categories) | (int(f.mask) << 32)
        return word - (1 << 64) if word >= 1 << 63 else word  # the same 64 bits, as an int64

    def set_changing_wall(self, b: int, seg: np.ndarray) -> None:
        """Move slot ``b``'s changing wall to ``seg`` = (x1, y1, x2, y2)."""
        shape, cap = self._walls[b]
        a, e = (float(seg[0]), float(seg[1])), (float(seg[2]), float(seg[3]))
        shape.unsafe_set_endpoints(a, e)
        cap.unsafe_set_offset(e)
        self.space.reindex_shape(shape)
        self.space.reindex_shape(cap)

    def move(self, b: int, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
        """Slot ``b``'s agent moved from (x, y) by (dx, dy) through Pymunk's Python API;
        returns where it ends (see the module docstring)."""
        space, flt, r = self.space, self.filters[b], self.radius
        hits = np.zeros(1 + 3 * MAX_HITS)
        nrm = np.zeros((MAX_NORMALS, 2))
        leg = _leg.py_func
        px, py, rx, ry, k = x, y, dx, dy, 0
        for _ in range(MAX_LEGS):
            found = space.segment_query((px, py), (px + rx, py + ry), r, flt)
            hits[0] = len(found)
            for i, q in enumerate(found[:MAX_HITS]):
                hits[1 + 3 * i: 4 + 3 * i] = (q.alpha, q.normal.x, q.normal.y)
            px, py, rx, ry, k, done = leg(hits, px, py, rx, ry, nrm, k)
            if done:
                break
        if px == x and py == y:
            return x, y
        if space.point_query_nearest((px, py), r + 0.5 * SKIN_MM, flt) is not None:
            return x, y
        return float(px), float(py)

    @property
    def handles(self) -> np.ndarray:
        """The addresses :func:`native_move` and :func:`native_set_wall` call (``H_*``)."""
        if not NATIVE:
            raise RuntimeError("compiled contact needs pymunk's cffi functions on an x86-64 or "
                               "AArch64 platform other than Windows")
        fn = [_ffi.addressof(_lib, n) for n in ("cpSpaceSegmentQuery", "cpSpacePointQueryNearest",
                                               "cpSegmentShapeSetEndpoints", "cpCircleShapeSetOffset",
                                               "cpSpaceReindexShape")]
        return np.array([int(_ffi.cast("uintptr_t", self.space._space)),
                         *(int(_ffi.cast("uintptr_t", f)) for f in fn), _collect.address],
                        dtype=np.int64)

    @property
    def wall_shapes(self) -> np.ndarray:
        """Each slot's changing wall and free-end circle as ``cpShape *`` addresses,
        (n_slots, 2), for :func:`native_set_wall` (valid as long as the space)."""
        return np.array([[int(_ffi.cast("uintptr_t", s._shape)), int(_ffi.cast("uintptr_t", c._shape))]
                         for s, c in self._walls], dtype=np.int64)

    @property
    def filter_words(self) -> np.ndarray:
        """:meth:`filter_word` of every slot, (n_slots,)."""
        return np.array([self.filter_word(b) for b in range(self.n_slots)], dtype=np.int64)

"""Plane geometry shared by the engine (free-move test) and the analysis (shortest paths).

Everything here is numba-compiled and pure: no Pymunk. Pymunk resolves contacts in
:mod:`dynrl_cli.world.physics`; this module only decides *whether* a move can touch a
wall (if it cannot, the engine moves the agent without calling Pymunk, bit-identically)
and measures distances for the docs and the ground truth.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dynrl_cli.world.layout import Layout


@nb.njit(cache=True, inline="always")
def point_segment_distance(
    px: float, py: float, x1: float, y1: float, x2: float, y2: float
) -> float:
    """Euclidean distance from point p to the segment (x1, y1)-(x2, y2)."""
    dx = x2 - x1
    dy = y2 - y1
    ll = dx * dx + dy * dy
    if ll == 0.0:
        return math.hypot(px - x1, py - y1)
    t = ((px - x1) * dx + (py - y1) * dy) / ll
    t = min(1.0, max(0.0, t))
    return math.hypot(px - (x1 + t * dx), py - (y1 + t * dy))


@nb.njit(cache=True, inline="always")
def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


@nb.njit(cache=True, inline="always")
def _segments_cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float,
                    dx: float, dy: float) -> bool:
    """Whether segments a-b and c-d properly cross (each one's ends on both sides of the other)."""
    d1 = _cross(bx - ax, by - ay, cx - ax, cy - ay)
    d2 = _cross(bx - ax, by - ay, dx - ax, dy - ay)
    d3 = _cross(dx - cx, dy - cy, ax - cx, ay - cy)
    d4 = _cross(dx - cx, dy - cy, bx - cx, by - cy)
    return ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
        (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0))


@nb.njit(cache=True)
def segment_segment_distance(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> float:
    """Distance between segments a-b and c-d (0 when they intersect)."""
    if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
        return 0.0
    m = point_segment_distance(ax, ay, cx, cy, dx, dy)
    m = min(m, point_segment_distance(bx, by, cx, cy, dx, dy))
    m = min(m, point_segment_distance(cx, cy, ax, ay, bx, by))
    m = min(m, point_segment_distance(dx, dy, ax, ay, bx, by))
    return m


@nb.njit(cache=True, inline="always")
def _point_segment_dist2(px: float, py: float, x1: float, y1: float, x2: float, y2: float) -> float:
    dx = x2 - x1
    dy = y2 - y1
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - x1) * dx + (py - y1) * dy) / ll
        t = min(1.0, max(0.0, t))
    ex = px - (x1 + t * dx)
    ey = py - (y1 + t * dy)
    return ex * ex + ey * ey


@nb.njit(cache=True)
def segments_within(ax: float, ay: float, bx: float, by: float, cx: float, cy: float,
                    dx: float, dy: float, lim: float) -> bool:
    """True when segments a-b and c-d come within distance ``lim`` of each other.

    Same answer as ``segment_segment_distance(...) <= lim`` up to rounding, but cheaper:
    a bounding-box test first, then squared distances (no square roots).
    """
    if (min(ax, bx) - max(cx, dx) > lim or min(cx, dx) - max(ax, bx) > lim
            or min(ay, by) - max(cy, dy) > lim or min(cy, dy) - max(ay, by) > lim):
        return False
    if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
        return True
    l2 = lim * lim
    return (_point_segment_dist2(ax, ay, cx, cy, dx, dy) <= l2
            or _point_segment_dist2(bx, by, cx, cy, dx, dy) <= l2
            or _point_segment_dist2(cx, cy, ax, ay, bx, by) <= l2
            or _point_segment_dist2(dx, dy, ax, ay, bx, by) <= l2)


@nb.njit(cache=True)
def min_distance_to_walls(px: float, py: float, segs: np.ndarray) -> float:
    """Smallest distance from a point to any segment of ``segs`` (shape (W, 4))."""
    best = np.inf
    for i in range(segs.shape[0]):
        d = point_segment_distance(px, py, segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3])
        best = min(best, d)
    return best


# 16-neighbourhood: the 8 king moves and the 8 knight moves. Paths on it are at most
# ~2.6% longer than Euclidean ones in open space.
_NEIGH = np.array(
    [[1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [-1, 1], [-1, -1], [1, -1],
     [2, 1], [1, 2], [-1, 2], [-2, 1], [-2, -1], [-1, -2], [1, -2], [2, -1]],
    dtype=np.int64,
)


@nb.njit(cache=True)
def _free_mask(nx: int, ny: int, res: float, w: float, h: float, segs: np.ndarray,
               radius: float) -> np.ndarray:
    free = np.zeros((nx, ny), dtype=np.bool_)
    for i in range(nx):
        x = (i + 0.5) * res
        for j in range(ny):
            y = (j + 0.5) * res
            if radius <= x <= w - radius and radius <= y <= h - radius:
                free[i, j] = min_distance_to_walls(x, y, segs) >= radius
    return free


@nb.njit(cache=True, inline="always")
def _sift_down(hd: np.ndarray, hi: np.ndarray, c: int, n: int) -> None:
    """Move entry c of the binary min-heap (keys ``hd``, items ``hi``, n entries) down
    until neither child is smaller."""
    while True:
        lft = 2 * c + 1
        if lft >= n:
            return
        m = lft
        if lft + 1 < n and hd[lft + 1] < hd[lft]:
            m = lft + 1
        if hd[m] < hd[c]:
            hd[m], hd[c] = hd[c], hd[m]
            hi[m], hi[c] = hi[c], hi[m]
            c = m
        else:
            return


@nb.njit(cache=True)
def _dijkstra(free: np.ndarray, sources: np.ndarray, res: float, heur: np.ndarray,
              target: np.ndarray) -> np.ndarray:
    """Shortest distances from ``sources`` over the free cells; with a heuristic, A*.

    The heap is keyed by distance + ``heur`` (all zeros: Dijkstra, the whole field). When
    ``target`` marks cells, the search stops once no cell left can give a smaller
    distance + ``heur`` at a target than the best found: ``heur`` must then be a
    consistent lower bound of the distance still to go (the straight line to the
    point the targets surround), and only the targets' distances are final.
    """
    nx, ny = free.shape
    dist = np.full((nx, ny), np.inf)
    best = np.inf
    # binary heap of (d, flat index)
    cap = nx * ny * 17 + 16
    hd = np.empty(cap)
    hi = np.empty(cap, dtype=np.int64)
    n = 0
    for k in range(sources.shape[0]):
        i, j = sources[k, 0], sources[k, 1]
        dist[i, j] = 0.0
        hd[n] = heur[i, j]
        hi[n] = i * ny + j
        if target[i, j]:
            best = min(best, heur[i, j])
        n += 1
    # heapify by sift-down from the middle
    for start in range(n // 2 - 1, -1, -1):
        _sift_down(hd, hi, start, n)
    while n > 0:
        d0 = hd[0]
        idx = hi[0]
        n -= 1
        hd[0] = hd[n]
        hi[0] = hi[n]
        _sift_down(hd, hi, 0, n)
        i = idx // ny
        j = idx % ny
        if d0 > dist[i, j] + heur[i, j]:
            continue
        if d0 >= best:
            break
        for k in range(_NEIGH.shape[0]):
            a = i + _NEIGH[k, 0]
            b = j + _NEIGH[k, 1]
            if a < 0 or b < 0 or a >= nx or b >= ny or not free[a, b]:
                continue
            ddx = _NEIGH[k, 0]
            ddy = _NEIGH[k, 1]
            if k >= 8:
                # knight move: both cells it passes between must be free too
                if abs(ddx) == 2:
                    ok = free[i + ddx // 2, j] and free[i + ddx // 2, b]
                else:
                    ok = free[i, j + ddy // 2] and free[a, j + ddy // 2]
                if not ok:
                    continue
            elif k >= 4 and not (free[a, j] and free[i, b]):
                continue
            step = res * math.hypot(ddx, ddy)
            nd = dist[i, j] + step
            if nd < dist[a, b]:
                dist[a, b] = nd
                if target[a, b]:
                    best = min(best, nd + heur[a, b])
                if n < cap:
                    hd[n] = nd + heur[a, b]
                    hi[n] = a * ny + b
                    c = n
                    n += 1
                    while c > 0:
                        p = (c - 1) // 2
                        if hd[c] < hd[p]:
                            hd[c], hd[p] = hd[p], hd[c]
                            hi[c], hi[p] = hi[p], hi[c]
                            c = p
                        else:
                            break
    return dist


@nb.njit(cache=True)
def _flood(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """The free cells 4-connected to ``sources``. Every diagonal or knight move of
    :func:`_dijkstra` needs the cells it passes between free, so these are exactly the
    cells it gives a finite distance."""
    nx, ny = free.shape
    seen = np.zeros((nx, ny), dtype=np.bool_)
    queue = np.empty(nx * ny, dtype=np.int64)
    n = 0
    for k in range(sources.shape[0]):
        i, j = sources[k, 0], sources[k, 1]
        if not seen[i, j]:
            seen[i, j] = True
            queue[n] = i * ny + j
            n += 1
    head = 0
    while head < n:
        i, j = queue[head] // ny, queue[head] % ny
        head += 1
        for k in range(4):
            a, b = i + _NEIGH[k, 0], j + _NEIGH[k, 1]
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                queue[n] = a * ny + b
                n += 1
    return seen


def free_mask_numpy(nx: int, ny: int, res: float, w: float, h: float, segs: np.ndarray,
                    radius: float) -> np.ndarray:
    """:func:`_free_mask` in NumPy: the same operations in the same order on whole arrays,
    so the same mask bit for bit (a test compares them), without compiling anything; the
    layout check of every run uses it."""
    xs = (np.arange(nx) + 0.5) * res
    ys = (np.arange(ny) + 0.5) * res
    x, y = xs[:, None], ys[None, :]
    best = np.full((nx, ny), np.inf)
    for x1, y1, x2, y2 in np.asarray(segs, dtype=np.float64).tolist():
        dx, dy = x2 - x1, y2 - y1
        ll = dx * dx + dy * dy
        if ll == 0.0:
            d = np.hypot(x - x1, y - y1)
        else:
            t = np.minimum(1.0, np.maximum(0.0, ((x - x1) * dx + (y - y1) * dy) / ll))
            d = np.hypot(x - (x1 + t * dx), y - (y1 + t * dy))
        best = np.minimum(best, d)
    inside = (radius <= x) & (x <= w - radius) & (radius <= y) & (y <= h - radius)
    return np.asarray(inside & (best >= radius))


def _grid(layout: Layout, progress: float, radius: float, res: float, compiled: bool = True
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The free mask of the room at ``progress`` on the grid of spacing ``res`` (from
    :func:`_free_mask`, or ``compiled=False`` from :func:`free_mask_numpy`), the grid
    points' x and y, and the free points of the goal area (i-major), as (n, 2) indices."""
    w, h = layout.room.width, layout.room.height
    nx, ny = int(round(w / res)), int(round(h / res))
    segs = np.vstack([layout.fixed_segments(), layout.changing_segment(progress)[None, :]])
    free = (_free_mask if compiled else free_mask_numpy)(nx, ny, res, w, h, segs, radius)
    g = layout.goal
    xs = (np.arange(nx) + 0.5) * res
    ys = (np.arange(ny) + 0.5) * res
    gi = np.where((xs >= g.x_min) & (xs <= g.x_max))[0]
    gj = np.where((ys >= g.y_min) & (ys <= g.y_max))[0]
    ii, jj = np.nonzero(free[np.ix_(gi, gj)])  # i-major, as the heap's order expects
    src = np.column_stack([gi[ii], gj[jj]]).astype(np.int64).reshape(-1, 2)
    return free, xs, ys, src


def goal_reachable(layout: Layout, progress: float, radius: float, res: float = 2.5) -> bool:
    """Whether :func:`shortest_path_length` is finite, without measuring it: a flood fill
    from the goal area on the NumPy free mask (2 s less to compile on a cold cache than
    the shortest path, which every run's layout check would otherwise compile)."""
    free, xs, ys, src = _grid(layout, progress, radius, res, compiled=False)
    if src.shape[0] == 0:
        return False
    seen = _flood(free, src)
    i, j = _start_cell(layout.start, res, xs.size, ys.size)
    return bool(seen[max(0, i - 1):i + 2, max(0, j - 1):j + 2].any())


def distance_field(layout: Layout, progress: float, radius: float, res: float = 2.5,
                   to: tuple[float, float] | None = None) -> tuple[np.ndarray, float]:
    """Shortest-path distance (mm) from every fine-grid point to the goal area.

    The agent is a disc of ``radius``: a point is free when its distance to every wall
    is at least ``radius`` (walls dilated by the radius). Paths use a 16-neighbourhood
    on a grid of spacing ``res`` mm, so lengths are slight over-estimates (at most
    about 2.6% in open space).

    Args:
        to: a point (mm): search only until the distances of the grid points around it
            are final (A*); elsewhere ``dist`` is then an upper bound or ``inf``.

    Returns:
        (dist, res): ``dist`` of shape (round(width/res), round(height/res)), indexed
        [i, j] for the point ((i + 0.5) res, (j + 0.5) res); ``inf`` where unreachable.
    """
    free, xs, ys, src = _grid(layout, progress, radius, res)
    nx, ny = free.shape
    if src.shape[0] == 0:
        return np.full((nx, ny), np.inf), res
    if to is None:
        return _dijkstra(free, src, res, np.zeros((nx, ny)), np.zeros((nx, ny), dtype=np.bool_)), res
    # A* towards ``to``: the straight line to it bounds every path still to go
    heur = np.hypot(xs[:, None] - to[0], ys[None, :] - to[1])
    target = np.zeros((nx, ny), dtype=np.bool_)
    i, j = _start_cell(to, res, nx, ny)
    target[max(0, i - 1):i + 2, max(0, j - 1):j + 2] = True
    return _dijkstra(free, src, res, heur, target), res


def _start_cell(start: tuple[float, float], res: float, nx: int, ny: int) -> tuple[int, int]:
    return (min(nx - 1, max(0, int(start[0] / res))), min(ny - 1, max(0, int(start[1] / res))))


def shortest_path_length(layout: Layout, progress: float, radius: float, res: float = 2.5
                         ) -> float:
    """Length in mm of the shortest path of the agent centre from start to goal (an A*
    search from the goal area that stops at the start)."""
    dist, res = distance_field(layout, progress, radius, res, to=layout.start)
    nx, ny = dist.shape
    i, j = _start_cell(layout.start, res, nx, ny)
    # the start may fall between grid points: take the best of the 2x2 neighbourhood
    best = np.inf
    for a in (i - 1, i, i + 1):
        for b in (j - 1, j, j + 1):
            if 0 <= a < nx and 0 <= b < ny and np.isfinite(dist[a, b]):
                px, py = (a + 0.5) * res, (b + 0.5) * res
                best = min(best, dist[a, b] + float(np.hypot(px - layout.start[0],
                                                             py - layout.start[1])))
    return float(best)

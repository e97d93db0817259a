"""How the agent moves when it touches nothing: the free-move test.

A move of displacement ``d`` whose swept disc stays farther than the agent's radius (plus
:data:`FREE_MARGIN_MM`) from every wall touches nothing, and Pymunk's queries
(:mod:`dynrl_cli.world.physics`) would end it exactly at ``p + d``. :func:`move_is_free`
decides whether a move is such a move, so the engine, the environment and the vector
environment skip the queries for it, bit-identically.

The compiled functions read the room from one float array, the *geometry array* of
:func:`geometry_array`, whose columns the ``G_*`` constants name.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from dynrl_cli.world.geometry import segments_within
from dynrl_cli.world.layout import Layout

# columns of the geometry array: room, grid, goal area, start, move, radius, the changing
# wall (fixed end, initial and final free end), the free-move margin and the moved goal
# area (the goal area itself when the layout has none)
(G_W, G_H, G_NX, G_NY, G_GX0, G_GY0, G_GX1, G_GY1, G_SX, G_SY, G_STEP, G_RADIUS,
 G_CFX, G_CFY, G_C0X, G_C0Y, G_C1X, G_C1Y, G_MARGIN, G_AX0, G_AY0, G_AX1,
 G_AY1) = range(23)
N_G = 23

#: Distance (mm) beyond the radius a free move keeps from every wall: at least the half
#: skin the contact keeps (physics.SKIN_MM / 2), so a free move ends where a queried one would.
FREE_MARGIN_MM = 1e-6


def geometry_array(layout: Layout, step_mm: float = 25.0, radius_mm: float = 25.0) -> np.ndarray:
    """The room and the agent's move as the compiled code reads them (``G_*`` columns)."""
    g = np.zeros(N_G)
    g[G_W], g[G_H] = layout.room.width, layout.room.height
    g[G_NX], g[G_NY] = layout.grid.nx, layout.grid.ny
    gl = layout.goal
    g[G_GX0], g[G_GY0], g[G_GX1], g[G_GY1] = gl.x_min, gl.y_min, gl.x_max, gl.y_max
    g[G_SX], g[G_SY] = layout.start
    g[G_STEP], g[G_RADIUS] = step_mm, radius_mm
    ga = layout.goal_after or gl
    g[G_AX0], g[G_AY0], g[G_AX1], g[G_AY1] = ga.x_min, ga.y_min, ga.x_max, ga.y_max
    cw = layout.changing_wall
    g[G_CFX], g[G_CFY] = cw.fixed_end
    g[G_C0X], g[G_C0Y] = cw.free_end
    g[G_C1X], g[G_C1Y] = cw.final_free_end
    g[G_MARGIN] = FREE_MARGIN_MM
    return g


@nb.njit(cache=True, inline="always")
def cell(g: np.ndarray, x: float, y: float) -> int:
    """State index (row-major from the bottom-left cell) of the point (x, y); inlined."""
    nx = int(g[G_NX])
    ny = int(g[G_NY])
    i = int(x * nx / g[G_W])
    j = int(y * ny / g[G_H])
    i = 0 if i < 0 else (nx - 1 if i >= nx else i)
    j = 0 if j < 0 else (ny - 1 if j >= ny else j)
    return j * nx + i


@nb.njit(cache=True)
def cell_of(g: np.ndarray, x: float, y: float) -> int:
    """State index (row-major from the bottom-left cell) of the point (x, y)."""
    return cell(g, x, y)


@nb.njit(cache=True)
def move_is_free(g: np.ndarray, segs: np.ndarray, wall: np.ndarray, x: float, y: float,
                 dx: float, dy: float) -> bool:
    """True when no point of the move (x, y) -> (x + dx, y + dy) comes within the
    agent's radius (plus a margin) of any wall, so the move ends at (x + dx, y + dy).

    ``segs`` are the fixed walls (W, 4), ``wall`` the changing wall (4,)."""
    lim = g[G_RADIUS] + g[G_MARGIN]
    ex = x + dx
    ey = y + dy
    for i in range(segs.shape[0]):
        if segments_within(x, y, ex, ey, segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3], lim):
            return False
    return not segments_within(x, y, ex, ey, wall[0], wall[1], wall[2], wall[3], lim)

"""Ground truth of a change: the optimal action per state, and the states a change affects.

From the shortest-path distance field to the goal (walls dilated by the agent radius, see
:func:`dynrl_cli.world.geometry.distance_field`), the optimal action of a state is the
one of the 8 moves that brings the agent closest to the goal, averaged over sample
points of the state's cell where the agent can stand. A state's *affected* when its
optimal action differs before and after the change; :func:`affected_by_change` gives that
mask for a change kind (the oracle's ground truth, and the analysis's).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from dynrl_cli.world.geometry import distance_field
from dynrl_cli.world.layout import GoalArea, Layout
from dynrl_cli.world.schedule import KIND_GOAL, KIND_NONE, KINDS

N_ACTIONS = 8


def _lookup(dist: np.ndarray, res: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    i = np.floor(x / res).astype(np.int64)
    j = np.floor(y / res).astype(np.int64)
    ok = (i >= 0) & (j >= 0) & (i < dist.shape[0]) & (j < dist.shape[1])
    out = np.full(x.shape, np.inf)
    out[ok] = dist[i[ok], j[ok]]
    return out


def optimal_actions(layout: Layout, progress: float, radius: float = 25.0, step: float = 25.0,
                    samples: int = 5, goal: GoalArea | None = None) -> np.ndarray:
    """Optimal action per state, shape (S,); -1 where the agent cannot stand in the cell
    or the goal cannot be reached from it; states inside the goal area get -1 too.

    For each of ``samples`` x ``samples`` points of a cell where the agent fits, each
    action's progress is ``d(p) - d(p + step * dir(a))`` (a move into a wall counts as no
    progress); the optimal action maximises the mean progress over the points.
    """
    lay = layout if goal is None else layout.model_copy(update={"goal": goal})
    dist, res = distance_field(lay, progress, radius)
    nx, ny = lay.grid.nx, lay.grid.ny
    cw, ch = lay.cell_size()
    offs = (np.arange(samples) + 0.5) / samples
    angles = np.arange(N_ACTIONS) * (2 * math.pi / N_ACTIONS)
    out = np.full(nx * ny, -1, dtype=np.int64)
    g = lay.goal
    for j in range(ny):
        for i in range(nx):
            px = ((i + offs) * cw)[:, None].repeat(samples, 1).ravel()
            py = ((j + offs) * ch)[None, :].repeat(samples, 0).ravel()
            d0 = _lookup(dist, res, px, py)
            ok = np.isfinite(d0)
            if not ok.any():
                continue
            px, py, d0 = px[ok], py[ok], d0[ok]
            inside = (px >= g.x_min) & (px <= g.x_max) & (py >= g.y_min) & (py <= g.y_max)
            if inside.all():
                continue
            gain = np.empty(N_ACTIONS)
            for a, th in enumerate(angles):
                d1 = _lookup(dist, res, px + step * math.cos(th), py + step * math.sin(th))
                d1 = np.where(np.isfinite(d1), d1, d0)
                gain[a] = float(np.mean(d0 - d1))
            out[j * nx + i] = int(np.argmax(gain))
    return out


def affected_states(layout: Layout, radius: float = 25.0, step: float = 25.0,
                    before: float = 0.0, after: float = 1.0,
                    goal_after: GoalArea | None = None) -> np.ndarray:
    """Boolean mask (S,) of the states whose optimal action differs before and after.

    ``before``/``after`` are wall progress values; ``goal_after`` a moved goal area (for a
    change of the reward function). States without an optimal action on either side are
    not affected.
    """
    a0 = optimal_actions(layout, before, radius, step)
    a1 = optimal_actions(layout, after, radius, step, goal=goal_after)
    return (a0 >= 0) & (a1 >= 0) & (a0 != a1)


def affected_by_change(layout: Layout, kind: str, radius: float = 25.0,
                       step: float = 25.0) -> np.ndarray:
    """The states a change of ``kind`` affects, (S,) bool, read-only; cached.

    For ``extend``, ``abrupt`` and ``retract`` the wall at its initial and its final
    length (:func:`affected_states` with progress 0 and 1); for ``goal`` the goal area and
    the layout's ``goal_after`` (no state when the layout has none); for ``none`` no state.

    Raises:
        ValueError: an unknown ``kind``.
    """
    if kind not in KINDS:
        raise ValueError(f"change kind must be one of {sorted(KINDS)}, got {kind!r}")
    return _affected(layout.model_dump_json(), KINDS[kind], float(radius), float(step))


@functools.lru_cache(maxsize=64)
def _affected(layout_json: str, kind: int, radius: float, step: float) -> np.ndarray:
    lay = Layout.model_validate_json(layout_json)
    if kind == KIND_NONE or (kind == KIND_GOAL and lay.goal_after is None):
        m = np.zeros(lay.n_states, dtype=bool)
    elif kind == KIND_GOAL:
        m = affected_states(lay, radius, step, 0.0, 0.0, lay.goal_after)
    else:
        m = affected_states(lay, radius, step, 0.0, 1.0)
    m.flags.writeable = False
    return m

"""Change schedules: episode -> progress of the changing wall in [0, 1]. Pure functions.

Episodes are numbered from 0; ``start`` is t_ES and ``duration`` the 175 episodes of the
paper's change.

- ``extend`` (the paper's schedule): progress ``clip((e - start) / duration, 0, 1)``: the wall
  has its initial length up to and including episode ``start``, a new length in each of
  the ``duration`` episodes after it, and its final length from ``start + duration``
  (t_EE) on.
- ``abrupt``: the same change in one episode: initial before ``start``, final from
  ``start`` on.
- ``retract``: extends as ``extend``, stays extended for ``hold`` episodes, then returns
  linearly over ``duration`` episodes to its initial length (a recurring change).
- ``goal``: the wall never moves; the goal area moves to the layout's ``goal_after``
  from episode ``start`` on (a change of the reward function), see :func:`goal_moved`.
- ``none``: nothing changes.
"""

from __future__ import annotations

import numba as nb

KIND_NONE, KIND_EXTEND, KIND_ABRUPT, KIND_RETRACT, KIND_GOAL = 0, 1, 2, 3, 4
KINDS = {"none": KIND_NONE, "extend": KIND_EXTEND, "abrupt": KIND_ABRUPT,
         "retract": KIND_RETRACT, "goal": KIND_GOAL}


@nb.njit(cache=True)
def _ramp(episode: int, start: int, duration: int) -> float:
    if episode <= start:
        return 0.0 if duration > 0 or episode < start else 1.0
    if duration <= 0:
        return 1.0
    p = (episode - start) / duration
    return 1.0 if p > 1.0 else p


@nb.njit(cache=True)
def wall_progress(kind: int, episode: int, start: int, duration: int, hold: int = 0) -> float:
    """Fraction of the change done in ``episode``: 0 = initial wall, 1 = final wall."""
    if kind == KIND_EXTEND:
        return _ramp(episode, start, duration)
    if kind == KIND_ABRUPT:
        return 1.0 if episode >= start else 0.0
    if kind == KIND_RETRACT:
        up = _ramp(episode, start, duration)
        back_start = start + duration + hold
        if episode <= back_start:
            return up
        return 1.0 - _ramp(episode, back_start, duration)
    return 0.0


@nb.njit(cache=True)
def goal_moved(kind: int, episode: int, start: int) -> bool:
    """Whether the goal area is the moved one in ``episode``."""
    return kind == KIND_GOAL and episode >= start


def progress(kind: str, episode: int, start: int, duration: int, hold: int = 0) -> float:
    """Python entry point of :func:`wall_progress` with the kind by name."""
    return float(wall_progress(KINDS[kind], episode, start, duration, hold))

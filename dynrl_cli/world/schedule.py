"""Change schedules: episode -> progress of the changing wall in [0, 1]. Pure functions.

``extend`` (SPEC section 1): from episode ``start`` to ``start + duration`` the free
end moves linearly to its final position, one new length per episode; episodes are
numbered from 0. Progress at episode e is ``clip((e - start) / duration, 0, 1)``: the
wall has its initial length up to and including episode ``start`` (t_ES), a new length
in each of the ``duration`` episodes after it, and its final length from
``start + duration`` (t_EE) on.
``none``: the wall never moves.
"""

from __future__ import annotations

import numba as nb

KIND_NONE, KIND_EXTEND = 0, 1
KINDS = {"none": KIND_NONE, "extend": KIND_EXTEND}


@nb.njit(cache=True)
def wall_progress(kind: int, episode: int, start: int, duration: int) -> float:
    """Fraction of the change done in ``episode``: 0 = initial wall, 1 = final wall."""
    if kind == KIND_NONE:
        return 0.0
    if episode <= start:
        return 0.0 if duration > 0 or episode < start else 1.0
    if duration <= 0:
        return 1.0
    p = (episode - start) / duration
    return 1.0 if p > 1.0 else p


def progress(kind: str, episode: int, start: int, duration: int) -> float:
    """Python entry point of :func:`wall_progress` with the kind by name."""
    return float(wall_progress(KINDS[kind], episode, start, duration))

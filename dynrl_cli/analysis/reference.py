"""The references every method of a change is measured against, from the geometry alone:
the shortest start-to-goal path before and after the change and the *closure* episode,
the first episode whose shortest path differs from the pre-change one.

This module is the one place the analysis asks for them; the closure episode itself comes
from :func:`dynrl_cli.world.closure.closure_episode`, the same episode ``dynrl layout``
prints and the closure-timed oracle fires in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from dynrl_cli.world.layout import Layout

#: Two shortest paths (mm) this close count as the same.
SAME_MM = 1e-6

def path_length(layout: Layout, progress: float, radius: float, goal_after: bool = False) -> float:
    """Shortest path (mm) of the agent centre with the changing wall at ``progress``
    (to ``goal_after`` if asked), by the world's geometry (which loads numba)."""
    if goal_after and layout.goal_after is None:
        return math.nan
    from dynrl_cli.world.geometry import shortest_path_length

    lay = layout.model_copy(update={"goal": layout.goal_after}) if goal_after else layout
    return float(shortest_path_length(lay, progress, radius))


@dataclass(frozen=True)
class ChangeReference:
    """Optimal steps around one change (episodes numbered from 0)."""

    before: float
    """Fewest steps to the goal before the change (shortest path / step)."""
    after: float
    """Fewest steps once the change is in effect (for retract: while extended)."""
    closure: int
    """First episode whose shortest path differs from the pre-change one (t_ES for the
    one-episode changes; T if it never does within ``episodes``)."""
    reopen: int
    """First episode from which the shortest path is the pre-change one again (retract's
    return), else a large number."""

    def optimum(self, episode: int) -> float:
        """Fewest steps in ``episode`` as the analysis counts it: ``after`` from the
        closure episode until the reopening, else ``before``."""
        return self.after if self.closure <= episode < self.reopen else self.before


def _first(lo: int, hi: int, pred: Callable[[int], bool]) -> int:
    """Smallest e in [lo, hi] with pred(e), for pred monotone (False ... True); hi + 1 if none."""
    if not pred(hi):
        return hi + 1
    while lo < hi:
        mid = (lo + hi) // 2
        if pred(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def change_reference(layout: Layout, kind: str, start: int, duration: int, hold: int,
                     radius: float, step: float, episodes: int) -> ChangeReference:
    """The optimal steps before/after a change and its closure episode, by bisection over
    the episodes of the change (the path length is monotone in the wall's progress).

    For ``none`` before = after and closure = ``episodes`` (nothing closes). Computed by
    the world's functions (numba); the analysis reads it from the results' facts
    (:func:`dynrl_cli.analysis.adaptation.reference_of`).
    """
    from dynrl_cli.world import closure as world_closure
    from dynrl_cli.world.schedule import progress

    never = 10 ** 12
    l0 = path_length(layout, 0.0, radius)
    if kind == "none":
        return ChangeReference(l0 / step, l0 / step, episodes, never)
    lg = path_length(layout, 0.0, radius, goal_after=True) if kind == "goal" else path_length(layout, 1.0, radius)
    at = world_closure.closure_episode(layout, kind, start, duration, radius)
    closure = episodes if at is None else min(int(at), episodes)
    reopen = never
    if kind == "retract" and closure < episodes:
        back = start + duration + hold

        def differs(e: int) -> bool:
            return world_closure.differs(l0, path_length(layout, progress(kind, e, start, duration, hold), radius))

        reopen = _first(back, back + duration, lambda e: not differs(e))
    return ChangeReference(l0 / step, lg / step, closure, reopen)

"""Change schedules: episode -> progress of the changing wall in [0, 1]; pure functions, and
:class:`ChangeSchedule`, the envs' counter of episodes that says where the schedule is.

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
import numpy as np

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


#: The phases of :attr:`ChangeSchedule.phase`, in the order a schedule passes through them.
PHASES = ("static", "before", "changing", "changed", "reverting", "restored")


class ChangeSchedule:
    """Where a change schedule is: the episode in progress, the change's progress and phase.

    The Gymnasium envs keep one as ``env.unwrapped.schedule``; each ``reset()`` starts
    the next episode (:meth:`begin`). The schedule does not know about seeds:
    ``reset(seed=...)`` seeds the env's random draws and leaves the episode count alone.
    One schedule can serve several envs (pass it as ``schedule=`` to each): every reset
    of any of them then takes the next episode of the common count.

    Args:
        kind: "extend", "abrupt", "retract", "goal" or "none" (see this module).
        start_episode: t_ES, the change start.
        duration_episodes: length of the ramp of "extend" and "retract".
        hold_episodes: episodes "retract" stays extended.

    Example:
        >>> s = ChangeSchedule("extend", start_episode=10, duration_episodes=4)
        >>> [s.begin() for _ in range(3)], s.phase
        ([0, 1, 2], 'before')
        >>> s.set_episode(12); s.begin(), s.progress, s.phase
        (12, 0.5, 'changing')
    """

    def __init__(self, kind: str = "extend", start_episode: int = 1500,
                 duration_episodes: int = 175, hold_episodes: int = 500) -> None:
        if kind not in KINDS:
            raise ValueError(f"ChangeSchedule: kind must be one of {sorted(KINDS)}, got {kind!r}")
        for name, v in (("start_episode", start_episode), ("duration_episodes", duration_episodes),
                        ("hold_episodes", hold_episodes)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"ChangeSchedule: {name} must be an integer >= 0, got {v!r}")
        self.kind = kind
        self.start_episode = int(start_episode)
        self.duration_episodes = int(duration_episodes)
        self.hold_episodes = int(hold_episodes)
        self._kind = KINDS[kind]
        self._episode = -1
        self._next = 0

    # -- the count ----------------------------------------------------------------------

    @property
    def episode(self) -> int:
        """The episode in progress (0-based; -1 before the first :meth:`begin`)."""
        return self._episode

    @property
    def next_episode(self) -> int:
        """The episode the next :meth:`begin` (the next ``reset()``) starts."""
        return self._next

    def set_episode(self, n: int) -> None:
        """Make the next ``reset()`` start episode ``n``; the count goes on from there.
        The episode in progress keeps its wall (a wall never moves within an episode)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 0 <= n < 2**62:
            raise ValueError(f"set_episode: n must be an integer >= 0, got {n!r}")
        self._next = int(n)

    def rewind(self) -> None:
        """Make the next ``reset()`` start episode 0 again."""
        self._next = 0

    def begin(self) -> int:
        """Start the next episode and return its number."""
        self._episode = self._next
        self._next = self._episode + 1
        return self._episode

    # -- what the schedule says ---------------------------------------------------------

    def progress_at(self, episode: int) -> float:
        """The change's progress in ``episode``: the wall's fraction of its move (0 =
        initial wall, 1 = final), or for "goal" 1.0 once the goal area has moved."""
        if self._kind == KIND_GOAL:
            return 1.0 if goal_moved(self._kind, episode, self.start_episode) else 0.0
        return float(wall_progress(self._kind, episode, self.start_episode,
                                   self.duration_episodes, self.hold_episodes))

    def wall_progress_at(self, episode: int) -> float:
        """The changing wall's progress in ``episode`` (0 for "goal" and "none")."""
        return float(wall_progress(self._kind, episode, self.start_episode,
                                   self.duration_episodes, self.hold_episodes))

    def goal_moved_at(self, episode: int) -> bool:
        """Whether the goal area is the moved one in ``episode``."""
        return bool(goal_moved(self._kind, episode, self.start_episode))

    def phase_at(self, episode: int) -> str:
        """One of :data:`PHASES`: "static" (kind "none"), "before" the change, "changing"
        (part of the ramp done), "changed" (the change complete), "reverting" ("retract"
        on its way back) and "restored" (back to the initial wall)."""
        if self._kind == KIND_NONE:
            return "static"
        p = self.progress_at(episode)
        if self._kind == KIND_RETRACT and episode > self.start_episode + self.duration_episodes \
                + self.hold_episodes:
            return "reverting" if p > 0.0 else "restored"
        if p >= 1.0:
            return "changed"
        return "changing" if p > 0.0 else "before"

    @property
    def progress(self) -> float:
        """:meth:`progress_at` the episode in progress (of episode 0 before the first)."""
        return self.progress_at(max(self._episode, 0))

    @property
    def phase(self) -> str:
        """:meth:`phase_at` the episode in progress (of episode 0 before the first)."""
        return self.phase_at(max(self._episode, 0))

    @property
    def active(self) -> bool:
        """Whether the world of the episode in progress differs from the initial one."""
        return self.progress > 0.0

    def __repr__(self) -> str:
        return (f"ChangeSchedule(kind={self.kind!r}, start_episode={self.start_episode}, "
                f"duration_episodes={self.duration_episodes}, hold_episodes={self.hold_episodes}; "
                f"episode={self._episode}, phase={self.phase!r})")

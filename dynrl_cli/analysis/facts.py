"""What the analysis asks of the world: the one door from ``analysis/`` to the geometry,
the ground truth, the change schedule and the simulator, each answer memoised.

Every such question (a shortest path, a change's references and closure episode, the
affected or reachable states, the wall's progress in an episode, fig. 1's rollouts) goes
through :func:`ask`, keyed by its arguments. The answers need numba's compiled geometry
and, for the rollouts, Pymunk: some 110 MB of libraries and most of a second to load.
``dynrl plot`` therefore asks them all in a child process first (:func:`start`), which
runs the very same functions on the same groups and sends back its memo; the drawing
process installs it (:func:`install`) and never loads numba or Pymunk. A question the
child did not foresee is answered in-process, so the numbers never depend on the child.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

_MEMO: dict[tuple[Hashable, ...], Any] = {}


def ask(what: str, key: tuple[Hashable, ...], compute: Callable[[], T]) -> T:
    """The memoised answer to question ``what`` with arguments ``key`` (``compute()`` once)."""
    k = (what, *key)
    if k not in _MEMO:
        _MEMO[k] = compute()
    return _MEMO[k]


def known() -> dict[tuple[Hashable, ...], Any]:
    """A copy of every answer so far."""
    return dict(_MEMO)


def install(answers: dict[tuple[Hashable, ...], Any]) -> None:
    """Add answers computed elsewhere (the child of :func:`start`)."""
    _MEMO.update(answers)


def forget() -> None:
    """Drop every answer (tests)."""
    _MEMO.clear()

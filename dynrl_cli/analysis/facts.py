"""What the analysis asks of the world: the one door from ``analysis/`` to the geometry,
the ground truth, the change schedule and the simulator, each answer memoised.

Every such question (a shortest path, a change's references and closure episode, the
affected or reachable states, the wall's progress in an episode, fig. 1's rollouts) goes
through :func:`ask`, keyed by its arguments. The answers need numba's compiled geometry
and, for the rollouts, Pymunk: some 110 MB of libraries and most of a second to load.
``dynrl plot`` therefore asks them all in a helper process first (:mod:`dynrl_cli.analysis.helper`), which
runs the very same functions on the same groups and sends back its memo; the drawing
process installs it (:func:`install`) and never loads numba or Pymunk. A question the
child did not foresee is answered in-process, so the numbers never depend on the child.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Hashable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")

_MEMO: dict[tuple[Hashable, ...], Any] = {}
_REFUSE = False


class NotYet(Exception):
    """Raised by :func:`ask` within :func:`known_only` for a question not answered yet."""


def ask(what: str, key: tuple[Hashable, ...], compute: Callable[[], T], *, cheap: bool = False) -> T:
    """The memoised answer to question ``what`` with arguments ``key`` (``compute()`` once).

    Args:
        cheap: computing it loads nothing (no numba, no Pymunk), so it is computed here
            even within :func:`known_only`.
    """
    k = (what, *key)
    if k not in _MEMO:
        if _REFUSE and not cheap:
            raise NotYet(what)
        _MEMO[k] = compute()
    return _MEMO[k]


@contextlib.contextmanager
def known_only() -> Iterator[None]:
    """Within it, :func:`ask` raises :class:`NotYet` instead of computing an answer that
    is not known (unless it is cheap): ``dynrl plot`` draws what it can while its helper
    is still answering, and nothing it draws then depends on an answer computed here."""
    global _REFUSE
    outer, _REFUSE = _REFUSE, True
    try:
        yield
    finally:
        _REFUSE = outer


def known() -> dict[tuple[Hashable, ...], Any]:
    """A copy of every answer so far."""
    return dict(_MEMO)


def install(answers: dict[tuple[Hashable, ...], Any]) -> None:
    """Add answers computed elsewhere (the answering process of ``dynrl plot``)."""
    _MEMO.update(answers)


def forget() -> None:
    """Drop every answer (tests)."""
    _MEMO.clear()

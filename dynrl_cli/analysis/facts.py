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
import hashlib
import os
import pickle
from collections.abc import Callable, Hashable, Iterator
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

_MEMO: dict[tuple[Hashable, ...], Any] = {}
_REFUSE = False
_DISK: Path | None = None
_MISS = object()


class NotYet(Exception):
    """Raised by :func:`ask` within :func:`known_only` for a question not answered yet."""


def ask(what: str, key: tuple[Hashable, ...], compute: Callable[[], T]) -> T:
    """The memoised answer to question ``what`` with arguments ``key`` (``compute()`` once;
    first looked up in the folder of :func:`persisting`, if any)."""
    k = (what, *key)
    if k not in _MEMO:
        if _DISK is not None:
            hit = _read(k)
            if hit is not _MISS:
                _MEMO[k] = hit
                return hit
        if _REFUSE:
            raise NotYet(what)
        _MEMO[k] = compute()
        if _DISK is not None:
            _write(k, _MEMO[k])
    return _MEMO[k]


@contextlib.contextmanager
def persisting(folder: Path | None) -> Iterator[None]:
    """Within it, keep every answer in ``folder`` too, and look there first (None: in
    memory only). ``dynrl plot``'s answering process asks within it, with
    :func:`dynrl_cli._jitcache.facts_folder`, so a room's shortest paths, closure and
    ground truth are computed once per version of the sources, not once per plot. An
    answer is a pure function of its key (the room's geometry, the change, a hash of the
    snapshot file's contents), so a kept answer is the answer."""
    global _DISK
    outer, _DISK = _DISK, folder
    try:
        yield
    finally:
        _DISK = outer


def _file(k: tuple[Hashable, ...]) -> Path:
    assert _DISK is not None
    return _DISK / (hashlib.sha256(repr(k).encode()).hexdigest()[:32] + ".pkl")


def _read(k: tuple[Hashable, ...]) -> Any:
    try:
        key, value = pickle.loads(_file(k).read_bytes())
    except Exception:  # missing, partial or unreadable: computed again
        return _MISS
    return value if key == repr(k) else _MISS


def _write(k: tuple[Hashable, ...], value: Any) -> None:
    path = _file(k)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(pickle.dumps((repr(k), value)))
        os.replace(tmp, path)  # atomic: a reader sees the whole answer or none
    except Exception:  # a cache that cannot be written only costs time
        with contextlib.suppress(OSError):
            tmp.unlink()


@contextlib.contextmanager
def known_only() -> Iterator[None]:
    """Within it, :func:`ask` raises :class:`NotYet` instead of computing an answer that
    is not known: ``dynrl plot`` draws what it can while its helper is still answering,
    and nothing it draws then depends on an answer computed here."""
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

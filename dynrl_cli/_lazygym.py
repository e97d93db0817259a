"""Run a function right after a module is first imported, without importing it now.

``import dynrl_cli`` registers the Gymnasium environment; importing Gymnasium for that
would cost every command (``dynrl --version`` included) most of a second. Instead a
finder on ``sys.meta_path`` waits for the first ``import gymnasium`` and registers the
environment as soon as that module has run, so ``import dynrl_cli`` then
``gymnasium.make("dynrl/DynamicPathPlanning-v0")`` works in either import order.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Callable, Sequence
from types import ModuleType

Before = Callable[[], Callable[[], None]]


class _Loader(importlib.abc.Loader):
    def __init__(self, inner: importlib.abc.Loader, then: Callable[[], None],
                 before: Before | None) -> None:
        self._inner = inner
        self._then = then
        self._before = before

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        undo = self._before() if self._before else None
        try:
            self._inner.exec_module(module)
        finally:
            if undo:
                undo()
        self._then()


class _Finder(importlib.abc.MetaPathFinder):
    def __init__(self, name: str, then: Callable[[], None],
                 before: Before | None = None) -> None:
        self._name = name
        self._then = then
        self._before = before

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != self._name:
            return None
        sys.meta_path.remove(self)  # once, and not for the search below
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find else None
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _Loader(spec.loader, self._then, self._before)
                return spec
        return None


def after_import(name: str, then: Callable[[], None], before: Before | None = None) -> None:
    """Call ``then()`` right after the module ``name`` is first imported (a dotted name
    works too). ``before()``, if given, runs just before the module's code and returns a
    function that is called right after it, whether the code raised or not."""
    if not any(isinstance(f, _Finder) and f._name == name for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder(name, then, before))

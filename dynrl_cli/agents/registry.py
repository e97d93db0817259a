"""Named change detectors and reactions for the env path (Python, not the compiled kernel).

:class:`~dynrl_cli.sb3.EntropyDetectionCallback` and
:class:`~dynrl_cli.wrappers.EntropyDetectionWrapper` take a detector and a reaction by
name (or as objects). A user's own detector (any object with ``update(x)`` and a
``drift_detected`` attribute, river's detectors included) or reaction (any callable
taking a :class:`~dynrl_cli.agents.streaming.Detection`) joins by
:func:`register_detector` / :func:`register_reaction`, without touching the kernel.

The batch engine (``dynrl run``, ``dynrl sweep``) keeps its compiled set
(:data:`COMPILED_DETECTORS`): a config naming a Python-registered detector is refused
with an error that says so.

Example:
    >>> class Threshold:
    ...     def __init__(self, level=0.5):
    ...         self.level, self.drift_detected = level, False
    ...     def update(self, x):
    ...         self.drift_detected = x > self.level
    ...         return self
    >>> register_detector("threshold", Threshold, replace=True)
    >>> make_detector("threshold", level=0.2).update(0.3).drift_detected
    True
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

#: The detectors the compiled batch engine runs (``detector.kind`` of a config).
COMPILED_DETECTORS = ("macd", "page_hinkley", "adwin", "oracle", "periodic")

Factory = Callable[..., Any] | str  # a callable, or "module:attribute" imported on first use

_DETECTORS: dict[str, Factory] = {
    "macd": "dynrl_cli.agents.streaming:EntropyMacd",
    "page_hinkley": "dynrl_cli.agents.streaming:PageHinkley",
    "adwin": "dynrl_cli.agents.streaming:Adwin",
}
_REACTIONS: dict[str, Factory] = {
    "boost_exploration": "dynrl_cli.sb3:BoostExploration",
    "reset_optimizer": "dynrl_cli.sb3:ResetOptimizer",
}


def _register(table: dict[str, Factory], what: str, name: str, factory: Factory,
              replace: bool) -> None:
    if not isinstance(name, str) or not name:
        raise ValueError(f"register_{what}: name must be a non-empty string, got {name!r}")
    if not (callable(factory) or isinstance(factory, str)):
        raise ValueError(f"register_{what}: {name!r}: the factory must be callable")
    if name in table and not replace:
        raise ValueError(f"register_{what}: {name!r} is already registered (replace=True "
                         "to replace it)")
    table[name] = factory


def _resolve(factory: Factory) -> Callable[..., Any]:
    if isinstance(factory, str):
        module, _, attr = factory.partition(":")
        return getattr(importlib.import_module(module), attr)
    return factory


def register_detector(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``make_detector(name, **kwargs)`` call ``factory(**kwargs)``. The detector it
    returns needs ``update(x)`` (one float) and a ``drift_detected`` attribute."""
    _register(_DETECTORS, "detector", name, factory, replace)


def register_reaction(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``make_reaction(name, **kwargs)`` call ``factory(**kwargs)``, which returns a
    callable taking one :class:`~dynrl_cli.agents.streaming.Detection`."""
    _register(_REACTIONS, "reaction", name, factory, replace)


def detectors() -> list[str]:
    """The names :func:`make_detector` knows."""
    return sorted(_DETECTORS)


def reactions() -> list[str]:
    """The names :func:`make_reaction` knows."""
    return sorted(_REACTIONS)


def make_detector(name: str, **kwargs: Any) -> Any:
    """A new detector of the registered ``name``."""
    if name not in _DETECTORS:
        raise ValueError(f"unknown detector {name!r}: registered are {', '.join(detectors())}")
    det = _resolve(_DETECTORS[name])(**kwargs)
    if not (callable(getattr(det, "update", None)) and hasattr(det, "drift_detected")):
        raise ValueError(f"detector {name!r}: needs update(x) and drift_detected")
    return det


def make_reaction(name: str, **kwargs: Any) -> Callable[[Any], Any]:
    """A new reaction of the registered ``name``."""
    if name not in _REACTIONS:
        raise ValueError(f"unknown reaction {name!r}: registered are {', '.join(reactions())}")
    r = _resolve(_REACTIONS[name])(**kwargs)
    if not callable(r):
        raise ValueError(f"reaction {name!r}: the factory must return a callable")
    return r


def compiled_only_error(kind: str) -> str | None:
    """The message for a config's ``detector.kind`` that names a Python-registered
    detector the batch engine cannot run (None if ``kind`` is not one)."""
    if kind in COMPILED_DETECTORS or kind not in _DETECTORS:
        return None
    return (f"{kind!r} is a Python detector (dynrl_cli.agents.registry); the batch engine "
            f"runs only its compiled detectors ({', '.join(COMPILED_DETECTORS)}). Run it "
            "through the env: dynrl_cli.sb3.EntropyDetectionCallback or "
            "dynrl_cli.wrappers.EntropyDetectionWrapper")

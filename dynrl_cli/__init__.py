"""dynrl: reinforcement learning in environments that change while the agent learns.

The Python API, at the top level and imported on first use (``import dynrl_cli`` stays
light): :func:`~dynrl_cli.api.run`, :func:`~dynrl_cli.api.sweep` and
:func:`~dynrl_cli.api.load_results`, each returning a pandas table. Importing the package
after Gymnasium registers the env ``dynrl/DynamicPathPlanning-v0`` (single and vector);
importing :mod:`dynrl_cli.env` always does (:mod:`dynrl_cli._gymreg`).
"""

import sys
from typing import Any

from dynrl_cli import _jitcache
from dynrl_cli._version import __version__

_jitcache.configure()  # before any module with compiled code is imported

__all__ = ["DynrlWarning", "__version__", "load_results", "run", "sweep"]

_API = ("run", "sweep", "load_results", "DynrlWarning")


def __getattr__(name: str) -> Any:
    """``dynrl_cli.run`` and friends, imported from :mod:`dynrl_cli.api` when first used."""
    if name in _API:
        from dynrl_cli import api

        return getattr(api, name)
    raise AttributeError(f"module 'dynrl_cli' has no attribute {name!r}")


# Gymnasium already imported: register now (importing it here would cost every command,
# `dynrl --version` included, most of a second; dynrl_cli.env registers on its import)
if "gymnasium" in sys.modules:
    from dynrl_cli._gymreg import register as _register

    _register()

"""dynrl: reinforcement learning in environments that change while the agent learns.

The Python API, at the top level and imported on first use (``import dynrl_cli`` stays
light): :func:`~dynrl_cli.api.run`, :func:`~dynrl_cli.api.sweep` and
:func:`~dynrl_cli.api.load_results`, each returning a pandas table. Importing the package
also registers the Gymnasium env ``dynrl/DynamicPathPlanning-v0`` (single and vector).
"""

import sys
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from dynrl_cli import _jitcache, _lazygym, _numbastart

_jitcache.configure()  # before any module with compiled code is imported
_numbastart.install()  # numba's start without SciPy's linear algebra

try:
    __version__ = version("dynrl")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["DynrlWarning", "__version__", "load_results", "run", "sweep"]

_API = ("run", "sweep", "load_results", "DynrlWarning")


def __getattr__(name: str) -> Any:
    """``dynrl_cli.run`` and friends, imported from :mod:`dynrl_cli.api` when first used."""
    if name in _API:
        from dynrl_cli import api

        return getattr(api, name)
    raise AttributeError(f"module 'dynrl_cli' has no attribute {name!r}")


def _register() -> None:
    import gymnasium

    if "dynrl/DynamicPathPlanning-v0" not in gymnasium.registry:
        gymnasium.register(
            id="dynrl/DynamicPathPlanning-v0",
            entry_point="dynrl_cli.env:DynamicPathPlanningEnv",
            vector_entry_point="dynrl_cli.vector_env:DynamicPathPlanningVectorEnv",
        )


# registers the env now if gymnasium is loaded, else as soon as it is imported: importing
# gymnasium (and numpy with it) costs most of a second, which `dynrl --version` should not pay
if "gymnasium" in sys.modules:
    _register()
else:
    _lazygym.after_import("gymnasium", _register)

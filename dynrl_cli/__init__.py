"""dynrl: reinforcement learning in environments that change while the agent learns."""

import sys
from importlib.metadata import PackageNotFoundError, version

from dynrl_cli import _jitcache, _lazygym

_jitcache.configure()  # before any module with compiled code is imported

try:
    __version__ = version("dynrl")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"


def _register() -> None:
    import gymnasium

    if "dynrl/DynamicPathPlanning-v0" not in gymnasium.registry:
        gymnasium.register(
            id="dynrl/DynamicPathPlanning-v0",
            entry_point="dynrl_cli.env:DynamicPathPlanningEnv",
        )


# registers the env now if gymnasium is loaded, else as soon as it is imported: importing
# gymnasium (and numpy with it) costs most of a second, which `dynrl --version` should not pay
if "gymnasium" in sys.modules:
    _register()
else:
    _lazygym.after_import("gymnasium", _register)

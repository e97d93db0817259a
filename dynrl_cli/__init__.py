"""dynrl: reinforcement learning in environments that change while the agent learns."""

from importlib.metadata import PackageNotFoundError, version

from dynrl_cli import _jitcache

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
            vector_entry_point="dynrl_cli.vector_env:DynamicPathPlanningVectorEnv",
        )


_register()

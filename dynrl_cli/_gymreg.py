"""Registering the Gymnasium environment ``dynrl/DynamicPathPlanning-v0`` (single and
vector).

Gymnasium 1.x has no plugin entry points (it loads no third-party registrations by
itself), and importing it costs most of a second, which ``dynrl --version`` should not
pay. So the env is registered by whichever comes second: ``import dynrl_cli`` registers
it when Gymnasium is already imported, and importing the env's own module
(:mod:`dynrl_cli.env`, which imports Gymnasium; :mod:`dynrl_cli.vector_env` imports it)
always does.
``gymnasium.make("dynrl_cli.env:dynrl/DynamicPathPlanning-v0")`` (Gymnasium's
``module:id`` form) therefore works in any import order.
"""

from __future__ import annotations

ENV_ID = "dynrl/DynamicPathPlanning-v0"


def register() -> None:
    """Register the env with Gymnasium (imported here), once."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="dynrl_cli.env:DynamicPathPlanningEnv",
            vector_entry_point="dynrl_cli.vector_env:DynamicPathPlanningVectorEnv",
        )

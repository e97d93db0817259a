"""The Gymnasium registration of the env: its id and the arguments of ``gymnasium.register``.

A leaf module (nothing imported) so that registering costs nothing; the env classes live
in :mod:`dynrl_cli.env` and :mod:`dynrl_cli.vector_env`.
"""

from __future__ import annotations

from typing import Any

ENV_ID = "dynrl/DynamicPathPlanning-v0"

#: ``gymnasium.register(**REGISTER_KWARGS)``. ``max_episode_steps`` is the env's default
#: ``max_steps``: ``gym.make`` wraps the env in ``TimeLimit`` with it (``env.spec`` shows
#: it, ``gym.make(..., max_episode_steps=n)`` sets another limit), and ``gym.make_vec``
#: passes it to the native vector env, which truncates there too.
REGISTER_KWARGS: dict[str, Any] = {
    "id": ENV_ID,
    "entry_point": "dynrl_cli.env:DynamicPathPlanningEnv",
    "vector_entry_point": "dynrl_cli.vector_env:DynamicPathPlanningVectorEnv",
    "max_episode_steps": 20_000,
}

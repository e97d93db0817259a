"""Trajectories of a learned Q-table, computed before any figure is drawn."""

from __future__ import annotations

import numpy as np

from dynrl_cli.analysis.groups import Group
from dynrl_cli.analysis.loading import Results


def greedy_trajectory(res: Results, g: Group, q: np.ndarray, episode: int, max_steps: int
                      ) -> tuple[np.ndarray, bool]:
    """Follow argmax Q (shape (S, A)) without heading noise, with the wall as in ``episode``.

    Returns:
        (xy, reached): agent-centre positions of shape (N, 2), and whether the goal was reached.
    """
    from dynrl_cli.env import DynamicPathPlanningEnv

    env = DynamicPathPlanningEnv(
        layout=res.layout_path, heading_noise_rad=0.0, change_start_episode=g.start,
        change_duration_episodes=g.duration, change_kind=g.kind, max_steps=max_steps,
        step_mm=res.step_mm, agent_radius_mm=res.radius, substeps=int(res.world.get("substeps", 2)))
    obs, info = env.reset(seed=0, options={"episode": episode})
    xy, reached = [obs], False
    for _ in range(max_steps):
        obs, _r, terminated, truncated, info = env.step(int(np.argmax(q[info["state"]])))
        xy.append(obs)
        if terminated or truncated:
            reached = terminated
            break
    env.close()
    return np.array(xy), reached

"""The Gymnasium environment."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import PAPER_LAYOUT
from gymnasium.utils.env_checker import check_env

import dynrl_cli  # noqa: F401  (registers the env)


def test_check_env() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", change_start_episode=1, change_duration_episodes=2)
    check_env(env.unwrapped)


def test_make_accepts_the_documented_kwargs_and_info() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", change_start_episode=1,
                   change_duration_episodes=2, heading_noise_rad=0.0, layout=str(PAPER_LAYOUT))
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [450.0, 50.0]
    assert info["change_episode"] == 0 and info["wall_end_x"] == 350.0
    obs, r, term, trunc, info = env.step(2)  # straight up, no noise
    assert obs.tolist() == [450.0, 75.0] and r == 0.0 and not term and not trunc
    walls = []
    for _ in range(4):
        _, info = env.reset()
        walls.append(info["wall_end_x"])
    assert walls == [350.0, 425.0, 500.0, 500.0]  # episodes 1..4: t_ES = 1, t_EE = 3


def test_reaching_the_goal_terminates_with_reward() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", heading_noise_rad=0.0)
    env.reset(seed=0)
    total, steps, term = 0.0, 0, False
    while not term:
        _, r, term, trunc, _ = env.step(2)
        total += float(r)
        steps += 1
        assert not trunc
    assert total == 10.0 and steps == 15  # 50 + 15 * 25 = 425


def test_seeded_rollouts_are_identical() -> None:
    def roll() -> list[float]:
        env = gym.make("dynrl/DynamicPathPlanning-v0")
        env.reset(seed=7)
        out = []
        for a in [0, 1, 2, 3, 4, 5, 6, 7] * 5:
            obs, *_ = env.step(a)
            out += obs.tolist()
        return out
    assert roll() == roll()


def test_truncation_and_bad_arguments() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", max_steps=3)
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(3)]
    assert flags == [False, False, True]
    with pytest.raises(ValueError, match="change_kind"):
        gym.make("dynrl/DynamicPathPlanning-v0", change_kind="melt")
    with pytest.raises(ValueError, match="action"):
        e = gym.make("dynrl/DynamicPathPlanning-v0").unwrapped
        e.reset(seed=0)
        e.step(9)


def test_render_rgb() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray) and img.shape[2] == 3 and img.dtype == np.uint8

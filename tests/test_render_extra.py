"""The ``render`` extra: render_mode="human" (pygame) and Gymnasium's RecordVideo (moviepy).

Skipped where the extra is not installed (``pip install ".[render]"``)."""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dynrl_cli  # noqa: F401  (registers the env)


def test_record_video_writes_an_mp4(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("dynrl/DynamicPathPlanning-v0", render_mode="rgb_array", max_steps=20),
                      str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(int(env.action_space.sample()))
        done = term or trunc
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    assert video.stat().st_size > 1000


def test_human_render_shows_the_frame_in_a_window(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", os.environ.get("SDL_VIDEODRIVER", "dummy"))
    env = gym.make("dynrl/DynamicPathPlanning-v0", render_mode="human", max_steps=5)
    env.reset(seed=0)
    env.step(0)
    assert env.render() is None
    import pygame

    shown = pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)
    picture = gym.make("dynrl/DynamicPathPlanning-v0", render_mode="rgb_array", max_steps=5)
    picture.reset(seed=0)
    picture.step(0)
    np.testing.assert_array_equal(shown, picture.render())
    env.close()

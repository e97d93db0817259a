"""The env with the libraries people pair it with: Gymnasium's wrappers, Stable-Baselines3.

Stable-Baselines3 and a CPU build of torch come with the `dev` extra (``make test``)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import PAPER_LAYOUT
from gymnasium.wrappers import RecordEpisodeStatistics, TimeLimit
from gymnasium.wrappers.vector import RecordEpisodeStatistics as VecRecordEpisodeStatistics

import dynrl_cli  # noqa: F401  (registers the env)

ENV_ID = "dynrl/DynamicPathPlanning-v0"


def test_schedule_counter_is_not_under_the_key_libraries_use() -> None:
    env = gym.make(ENV_ID, change_start_episode=1, change_duration_episodes=2)
    _, info = env.reset(seed=0)
    assert "episode" not in info and info["change_episode"] == 0
    _, info = env.reset()
    assert info["change_episode"] == 1


def test_record_episode_statistics_and_time_limit() -> None:
    env = RecordEpisodeStatistics(TimeLimit(gym.make(ENV_ID, heading_noise_rad=0.0), 7))
    env.reset(seed=0)
    rewards, lengths = [], []
    for _ in range(3):
        done = False
        while not done:
            _, _, term, trunc, info = env.step(0)  # into the right wall: never the goal
            done = term or trunc
        assert trunc and not term  # TimeLimit cut it
        rewards.append(info["episode"]["r"])
        lengths.append(info["episode"]["l"])
        assert info["change_episode"] == len(lengths) - 1  # the env's own counter is intact
        env.reset()
    assert lengths == [7, 7, 7] and rewards == [0.0, 0.0, 0.0]
    # straight up reaches the goal after 15 steps: under a limit of 20, reward 10 recorded
    env = RecordEpisodeStatistics(TimeLimit(gym.make(ENV_ID, heading_noise_rad=0.0), 20))
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(2)
        done = term or trunc
    assert term and not trunc
    assert info["episode"]["r"] == 10.0 and info["episode"]["l"] == 15


@pytest.mark.parametrize("mode", ["sync", "vector_entry_point"])
def test_vector_record_episode_statistics(mode: str) -> None:
    venv = VecRecordEpisodeStatistics(gym.make_vec(ENV_ID, num_envs=3, vectorization_mode=mode,
                                                   heading_noise_rad=0.0, max_steps=5))
    venv.reset(seed=0)
    seen = 0
    for _ in range(12):
        _, _, term, trunc, info = venv.step(np.zeros(3, dtype=np.int64))
        if "episode" in info:
            done = info["_episode"]
            assert (done == (term | trunc)).all()
            assert (info["episode"]["l"][done] == 5).all()
            assert (info["episode"]["r"][done] == 0.0).all()
            seen += int(done.sum())
    assert seen == 6  # steps 5 and 11 end an episode of each env (autoreset on 6)


def test_stable_baselines3_ppo_trains_and_logs() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make(ENV_ID, max_steps=64, change_start_episode=2, change_duration_episodes=2)
    model = sb3.PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0,
                    verbose=1, device="cpu")
    model.learn(total_timesteps=256)  # two rollouts: dump_logs reads the episode statistics
    assert model.num_timesteps >= 256
    assert len(model.ep_info_buffer) >= 3  # Monitor's episode statistics, from info["episode"]
    assert all(ep["l"] <= 64 for ep in model.ep_info_buffer)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert env.action_space.contains(int(action))


def test_stable_baselines3_dqn_trains_and_logs() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make(ENV_ID, max_steps=50)
    model = sb3.DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, train_freq=4,
                    seed=0, verbose=1, device="cpu")
    model.learn(total_timesteps=300, log_interval=1)
    assert model.num_timesteps >= 300 and len(model.ep_info_buffer) >= 5


def test_env_arguments_are_checked_like_the_config(tmp_path: Path) -> None:
    bad = [({"step_mm": -1.0}, "step_mm"), ({"step_mm": float("nan")}, "step_mm"),
           ({"agent_radius_mm": 1e9}, "agent_radius_mm"),
           ({"heading_noise_rad": float("inf")}, "heading_noise_rad"),
           ({"heading_noise_rad": -0.1}, "heading_noise_rad"),
           ({"max_steps": 2.5}, "max_steps"), ({"max_steps": 0}, "max_steps"),
           ({"max_steps": 10**30}, "max_steps"),
           ({"change_start_episode": -3}, "change_start_episode"),
           ({"change_start_episode": 1.5}, "change_start_episode"),
           ({"change_start_episode": True}, "change_start_episode"),
           ({"change_kind": "melt"}, "change_kind")]
    for kwargs, name in bad:
        with pytest.raises(ValueError, match=name):
            gym.make(ENV_ID, **kwargs)
        with pytest.raises(ValueError, match=name):
            gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    env = gym.make(ENV_ID).unwrapped
    for value in (-1, 2.5, float("nan"), True, 10**30, "3"):
        with pytest.raises(ValueError, match="episode"):
            env.reset(seed=0, options={"episode": value})
    _, info = env.reset(seed=0, options={"episode": 7})
    assert info["change_episode"] == 7
    lay = yaml.safe_load(PAPER_LAYOUT.read_text())
    lay.pop("goal_after", None)
    p = tmp_path / "no_goal_after.yaml"
    p.write_text(yaml.safe_dump(lay))
    with pytest.raises(ValueError, match="goal_after"):
        gym.make(ENV_ID, layout=str(p), change_kind="goal")
    gym.make(ENV_ID, layout=str(p), change_kind="extend")  # fine without the goal change


def test_step_after_the_episode_ended_is_refused() -> None:
    env = gym.make(ENV_ID, heading_noise_rad=0.0).unwrapped
    env.reset(seed=0)
    total, term = 0.0, False
    while not term:
        _, r, term, _, _ = env.step(2)
        total += float(r)
    assert total == 10.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(2)  # no second reward 10 for standing in the goal
    env.reset()
    env.step(2)  # a new episode steps again
    trunc_env = gym.make(ENV_ID, max_steps=2).unwrapped
    trunc_env.reset(seed=0)
    trunc_env.step(0)
    assert trunc_env.step(0)[3] is True
    with pytest.raises(RuntimeError, match="reset"):
        trunc_env.step(0)

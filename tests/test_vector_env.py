"""The native vector env: each sub-env is the single env with the same seed, move for move."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import dynrl_cli  # noqa: F401  (registers the env)
from dynrl_cli.vector_env import DynamicPathPlanningVectorEnv

ENV_ID = "dynrl/DynamicPathPlanning-v0"
KW = {"change_start_episode": 2, "change_duration_episodes": 2, "max_steps": 150}


def _single_trajectories(n: int, seed: int, actions: np.ndarray, kw: dict) -> list[list[tuple]]:
    """What n single envs seeded seed + i do under the actions, with NEXT_STEP autoreset."""
    out = []
    for i in range(n):
        env = gym.make(ENV_ID, **kw).unwrapped
        obs, info = env.reset(seed=seed + i)
        traj = [(obs.tolist(), 0.0, False, False, info["change_episode"], info["state"])]
        done = False
        for t in range(actions.shape[0]):
            if done:
                obs, info = env.reset()
                r, term, trunc = 0.0, False, False
            else:
                obs, r, term, trunc, info = env.step(int(actions[t, i]))
            done = term or trunc
            traj.append((obs.tolist(), float(r), bool(term), bool(trunc), info["change_episode"],
                         info["state"]))
        out.append(traj)
    return out


def _vector_trajectories(venv: Any, seed: int, actions: np.ndarray) -> list[list[tuple[Any, ...]]]:
    """Each sub-env's (obs, reward, terminated, truncated, change_episode, state) per step
    from ``reset(seed)`` under ``actions`` (steps, n); every step's info mask is full."""
    n = actions.shape[1]
    obs, info = venv.reset(seed=seed)
    got = [[(obs[i].tolist(), 0.0, False, False, int(info["change_episode"][i]),
             int(info["state"][i]))] for i in range(n)]
    for t in range(actions.shape[0]):
        obs, r, term, trunc, info = venv.step(actions[t])
        assert info["_change_episode"].all()
        for i in range(n):
            got[i].append((obs[i].tolist(), float(r[i]), bool(term[i]), bool(trunc[i]),
                           int(info["change_episode"][i]), int(info["state"][i])))
    return got


@pytest.mark.parametrize("n", [1, 33])
def test_each_sub_env_is_the_single_env_with_the_same_seed(n: int) -> None:
    steps = 700
    actions = np.random.default_rng(n).integers(0, 8, size=(steps, n))
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **KW)
    assert isinstance(venv.unwrapped, DynamicPathPlanningVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    got = _vector_trajectories(venv, 10, actions)
    want = _single_trajectories(n, 10, actions, KW)
    for i in range(n):
        assert got[i] == want[i], f"sub-env {i} differs"
    # the episodes ended (truncated at 150 steps) and the schedule moved on: several
    # episodes per sub-env, so autoreset and the wall's schedule are both exercised
    assert min(tr[-1][4] for tr in got) >= 3


def test_many_envs_with_goals_reached_and_truncations_match_single_envs() -> None:
    # 40 sub-envs (more than the 31 agents one Pymunk space can hold) for 1000 steps,
    # long enough for random walks to reach the goal: terminations, truncations and the
    # resets after both, each sub-env against its single env
    n, steps = 40, 1000
    kw = {"change_start_episode": 1, "change_duration_episodes": 3, "max_steps": 400}
    actions = np.random.default_rng(7).integers(0, 8, size=(steps, n))
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    got = _vector_trajectories(venv, 100, actions)
    want = _single_trajectories(n, 100, actions, kw)
    for i in range(n):
        assert got[i] == want[i], f"sub-env {i} differs"
    assert sum(row[2] for tr in got for row in tr) >= 3  # goals reached
    assert sum(row[3] for tr in got for row in tr) >= 40  # episodes cut at 400 steps


def test_sync_vector_env_gives_the_same_trajectories() -> None:
    # Gymnasium's own SyncVectorEnv (NEXT_STEP autoreset) over single envs: the same
    # observations, rewards, terminations, truncations and infos, step for step
    n, steps = 6, 1000
    kw = {**KW, "max_steps": 300}
    actions = np.random.default_rng(1).integers(0, 8, size=(steps, n))
    runs = []
    for mode in ("vector_entry_point", "sync"):
        venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode=mode, **kw)
        obs, _ = venv.reset(seed=3)
        rows = [obs.copy()]
        for t in range(steps):
            obs, r, term, trunc, info = venv.step(actions[t])
            rows.append(np.c_[obs, r, term, trunc, info["change_episode"], info["wall_end_x"],
                              info["state"], info["steps"]])
        runs.append(rows)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)
    ended = np.array([row[:, 3:5].any() for row in runs[0][1:]])
    assert ended.sum() >= 3  # the autoreset path was taken


def test_next_step_autoreset_ignores_the_action_and_outputs_are_fresh() -> None:
    n = 3
    venv = DynamicPathPlanningVectorEnv(num_envs=n, max_steps=5, change_start_episode=2,
                                        change_duration_episodes=2)
    obs0, info = venv.reset(seed=0)
    assert info["_state"].all() and not info["_state"].flags.writeable
    for _ in range(5):
        obs, r, term, trunc, info = venv.step(np.array([1, 2, 3]))
    assert trunc.all() and not term.any() and info["steps"].tolist() == [5] * n
    kept = obs.copy()
    obs[:] = -1.0  # the caller's arrays are its own
    r[:] = 99.0
    # the next step resets every sub-env, whatever the actions: start position, reward 0
    a = venv.step(np.array([0, 0, 0]))
    venv2 = DynamicPathPlanningVectorEnv(num_envs=n, max_steps=5, change_start_episode=2,
                                         change_duration_episodes=2)
    venv2.reset(seed=0)
    for _ in range(5):
        o2, *_ = venv2.step(np.array([1, 2, 3]))
    np.testing.assert_array_equal(o2, kept)
    b = venv2.step(np.array([7, 5, 6]))
    for x, y in zip(a[:4], b[:4], strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a[0], obs0)
    assert a[1].tolist() == [0.0] * n and not a[2].any() and not a[3].any()
    assert a[4]["steps"].tolist() == [0] * n and a[4]["change_episode"].tolist() == [1] * n
    # and the step after that moves again
    obs, *_ = venv.step(np.array([2, 2, 2]))
    assert not np.array_equal(obs, obs0)


def test_reset_options_and_bad_input() -> None:
    venv = DynamicPathPlanningVectorEnv(num_envs=3, **KW)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(3, dtype=np.int64))
    obs, info = venv.reset(seed=[5, 6, 7], options={"episode": 4})
    assert info["change_episode"].tolist() == [4, 4, 4]
    assert info["wall_end_x"].tolist() == [500.0] * 3  # t_ES 2 + 2 episodes: fully extended
    venv.step(np.array([2, 2, 2]))
    mask = np.array([True, False, False])
    obs, info = venv.reset(options={"reset_mask": mask})
    assert info["change_episode"].tolist() == [5, 4, 4] and info["steps"].tolist() == [0, 1, 1]
    for bad in (np.array([0, 8, 1]), np.array([0, 1]), np.array([0.5, 1, 1])):
        with pytest.raises(ValueError, match="actions"):
            venv.step(bad)
    with pytest.raises(ValueError, match="num_envs"):
        DynamicPathPlanningVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="episode"):
        venv.reset(options={"episode": -1})

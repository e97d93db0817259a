"""Stable-Baselines3: the native vector env as a VecEnv, the detection callback and
reactions, and the Gymnasium wrapper that watches any agent's policy entropy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dynrl_cli  # noqa: F401  (registers the env)
from dynrl_cli._envspec import ENV_ID
from dynrl_cli.agents.streaming import boltzmann, normalised_entropy

sb3 = pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

from dynrl_cli.sb3 import (  # noqa: E402
    BoostExploration,
    EntropyDetectionCallback,
    NativeVecEnv,
    policy_probs,
)
from dynrl_cli.wrappers import EntropyDetectionWrapper  # noqa: E402

KW = {"max_steps": 30, "change_start_episode": 2, "change_duration_episodes": 2}


def _native(n: int, **kw: object) -> NativeVecEnv:
    return NativeVecEnv(gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw))


def test_the_adapter_makes_dummy_vec_envs_trajectories() -> None:
    # SB3's own DummyVecEnv over single envs: same seeds, same actions, the same steps,
    # episode ends, terminal observations and truncation flags
    a = _native(3, **KW)
    b = DummyVecEnv([lambda: gym.make(ENV_ID, **KW) for _ in range(3)])
    a.seed(5)
    b.seed(5)
    assert np.array_equal(a.reset(), b.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(200):
        act = rng.integers(0, 8, 3)
        (oa, ra, da, ia), (ob, rb, db, ib) = a.step(act), b.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)
        for i in range(3):
            assert ia[i]["TimeLimit.truncated"] == ib[i]["TimeLimit.truncated"]
            assert ia[i]["change_episode"] == ib[i]["change_episode"]
            assert ("terminal_observation" in ia[i]) == ("terminal_observation" in ib[i]) == da[i]
            if da[i]:
                assert np.array_equal(ia[i]["terminal_observation"], ib[i]["terminal_observation"])
                assert a.reset_infos[i]["steps"] == 0
        ends += int(da.sum())
    assert ends >= 15 and a.get_attr("num_envs") == [3, 3, 3]
    with pytest.raises(ValueError, match="DynamicPathPlanningVectorEnv"):
        NativeVecEnv(gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync"))


def test_ppo_trains_on_the_adapter_through_vec_monitor() -> None:
    venv = VecMonitor(_native(4, **KW))
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) == 16 and all(ep["l"] <= 30 for ep in model.ep_info_buffer)


def test_policy_probs_of_dqn_and_ppo() -> None:
    env = gym.make(ENV_ID, obs_scale="unit")
    obs = np.array([[0.9, 0.1], [0.2, 0.7]], dtype=np.float32)
    dqn = sb3.DQN("MlpPolicy", env, seed=0, device="cpu")
    with torch.no_grad():
        q = dqn.q_net(torch.as_tensor(obs)).numpy()
    for t in (0.1, 1.0):
        p = policy_probs(dqn, t)(obs)
        np.testing.assert_allclose(p, np.exp(q / t) / np.exp(q / t).sum(axis=1, keepdims=True), rtol=1e-5)
    ppo = sb3.PPO("MlpPolicy", env, seed=0, device="cpu")
    p = policy_probs(ppo)(obs)
    with torch.no_grad():
        lp = np.stack([ppo.policy.evaluate_actions(torch.as_tensor(obs), torch.full((2,), a))[1].numpy()
                       for a in range(8)], axis=1)
    np.testing.assert_allclose(p, np.exp(lp), rtol=1e-5)
    with pytest.raises(ValueError, match="temperature"):
        policy_probs(dqn, 0.0)


class _Every:
    """A user's detector: fires on every k-th sample and keeps the samples."""

    def __init__(self, k: int = 40) -> None:
        self.k, self.n, self.seen, self.drift_detected = k, 0, [], False

    def update(self, x: float) -> _Every:
        self.n += 1
        self.seen.append(x)
        self.drift_detected = self.n % self.k == 0
        return self


def test_callback_feeds_dqn_entropy_per_cell_and_reacts() -> None:
    env = gym.make(ENV_ID, max_steps=50, obs_scale="unit")
    model = sb3.DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, train_freq=4,
                    exploration_final_eps=0.02, exploration_fraction=0.1, seed=0, device="cpu")
    made: list[_Every] = []

    def new() -> _Every:
        made.append(_Every(10))
        return made[-1]

    boost = BoostExploration(epsilon=0.9, steps=100_000)
    events = []
    cb = EntropyDetectionCallback(new, per="cell", sample="all",
                                  reaction=lambda ev: (events.append(ev), boost(ev)))
    model.learn(total_timesteps=400, callback=cb)
    det = cb.watch.detections
    assert det and events == det and all(ev.agent is model for ev in det)
    assert all(isinstance(ev.cell, int) and 0 <= ev.cell < 400 for ev in det)
    assert cb.watch.samples == 399  # every step but the first (its state came before the callback)
    assert all(0.0 <= x <= 1.0 for d in made for x in d.seen)
    assert model.exploration_rate > 0.5  # the boost holds epsilon up after the detections
    assert sum(d.n for d in made) == 399 and len(made) >= len({ev.cell for ev in det})


def test_callback_on_ppo_with_the_papers_detector_for_the_whole_policy() -> None:
    venv = VecMonitor(_native(2, **KW))
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    cb = EntropyDetectionCallback("macd", per="policy", sample="greedy")
    model.learn(total_timesteps=256, callback=cb)
    assert 0 < cb.watch.samples <= 2 * 127
    assert all(ev.cell is None for ev in cb.watch.detections)
    with pytest.raises(ValueError, match="sample"):
        EntropyDetectionCallback(sample="some")


def test_the_wrapper_watches_a_tabular_agent() -> None:
    rng = np.random.default_rng(0)
    Q = rng.normal(size=(400, 8))
    cells: list[int] = []

    def probs(obs: np.ndarray) -> np.ndarray:  # the Boltzmann policy of the Q-table row
        return boltzmann(Q[cells[-1]][None], 0.5)

    seen: list[_Every] = []
    env = EntropyDetectionWrapper(gym.make(ENV_ID, max_steps=40), probs,
                                  detector=lambda: (seen.append(_Every(5)), seen[-1])[1],
                                  per="cell", sample="all", agent="me")
    obs, info = env.reset(seed=0)
    cells.append(info["state"])
    flags, acted = [], []
    for _ in range(60):
        acted.append(cells[-1])
        obs, _, term, trunc, info = env.step(int(rng.integers(8)))
        flags.append(info["dynrl/detected"])
        if term or trunc:
            obs, info = env.reset()
        cells.append(info["state"])
    det = env.watch.detections
    assert sum(flags) == len(det) > 0 and all(ev.agent == "me" for ev in det)
    # each cell's detector got the entropies of that cell's row
    for d in seen:
        assert len(set(np.round(d.seen, 12))) == 1
    want = {c: float(normalised_entropy(boltzmann(Q[c][None], 0.5))[0]) for c in set(acted)}
    assert sorted(round(d.seen[0], 12) for d in seen) == sorted(round(want[c], 12) for c in set(acted))

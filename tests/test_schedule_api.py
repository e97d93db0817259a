"""The change schedule as an object, the observation options and the registration."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

import dynrl_cli  # noqa: F401  (registers the env)
from dynrl_cli._envspec import ENV_ID, REGISTER_KWARGS
from dynrl_cli.world.schedule import PHASES, ChangeSchedule

KW = {"change_start_episode": 100, "change_duration_episodes": 50}  # wall end 350 -> 500 mm


def test_a_seeded_reset_after_300_episodes_keeps_the_schedule() -> None:
    env = gym.make(ENV_ID, **KW)
    sch = env.unwrapped.schedule
    _, info = env.reset(seed=0)
    assert (sch.episode, sch.phase, info["wall_end_x"]) == (0, "before", 350.0)
    for _ in range(300):
        _, info = env.reset()
    assert info["dynrl/episode"] == 300 and info["wall_end_x"] == 500.0
    _, info = env.reset(seed=123)  # e.g. seeding an evaluation run: the count goes on
    assert info["dynrl/episode"] == info["change_episode"] == sch.episode == 301
    assert info["wall_end_x"] == 500.0 and sch.progress == 1.0 and sch.phase == "changed"
    assert info["dynrl/progress"] == 1.0 and info["dynrl/phase"] == "changed"
    _, info = env.reset(seed=123, options={"rewind": True})  # rewinding is explicit
    assert info["dynrl/episode"] == 0 and info["wall_end_x"] == 350.0


def test_set_episode_moves_the_wall_at_the_next_reset() -> None:
    env = gym.make(ENV_ID, heading_noise_rad=0.0, **KW)
    sch = env.unwrapped.schedule
    env.reset(seed=0)
    sch.set_episode(125)
    assert sch.episode == 0 and sch.next_episode == 125  # the episode in progress keeps its wall
    _, info = env.reset()
    assert info["dynrl/episode"] == 125 and info["wall_end_x"] == 425.0  # 350 + 0.5 * 150
    assert (sch.progress, sch.phase, sch.active) == (0.5, "changing", True)
    _, info = env.reset()
    assert info["dynrl/episode"] == 126 and info["wall_end_x"] == 428.0
    sch.set_episode(10)
    assert env.reset()[1]["wall_end_x"] == 350.0 and not sch.active
    with pytest.raises(ValueError, match="set_episode"):
        sch.set_episode(-1)


def test_phases_of_each_kind() -> None:
    s = ChangeSchedule("retract", start_episode=2, duration_episodes=2, hold_episodes=1)
    got = [(s.phase_at(e), s.progress_at(e)) for e in range(9)]
    assert got == [("before", 0.0), ("before", 0.0), ("before", 0.0), ("changing", 0.5),
                   ("changed", 1.0), ("changed", 1.0), ("reverting", 0.5), ("restored", 0.0),
                   ("restored", 0.0)]
    assert [ChangeSchedule("abrupt", 2).phase_at(e) for e in (1, 2)] == ["before", "changed"]
    g = ChangeSchedule("goal", 2)
    assert [(g.phase_at(e), g.progress_at(e), g.wall_progress_at(e)) for e in (1, 2)] == [
        ("before", 0.0, 0.0), ("changed", 1.0, 0.0)]
    assert ChangeSchedule("none").phase_at(5000) == "static"
    assert set(PHASES) >= {p for p, _ in got}
    with pytest.raises(ValueError, match="kind"):
        ChangeSchedule("melt")


def test_the_observation_flag_adds_the_wall_state_and_scaling() -> None:
    env = gym.make(ENV_ID, obs_wall=True, **KW)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,) and obs.tolist() == [450.0, 50.0, 0.0]
    assert env.observation_space.contains(obs)
    env.unwrapped.schedule.set_episode(110)
    obs, _ = env.reset()
    assert obs[2] == pytest.approx(0.2) and env.observation_space.contains(obs)
    obs, *_ = env.step(0)
    assert obs[2] == pytest.approx(0.2)  # every observation of the episode carries it
    for scale, want in (("unit", [0.9, 0.1]), ("symmetric", [0.8, -0.8])):
        env = gym.make(ENV_ID, obs_scale=scale, obs_wall=True, change_kind="abrupt",
                       change_start_episode=1)
        obs, _ = env.reset(seed=0)
        assert obs.dtype == np.float32 and env.observation_space.dtype == np.float32
        np.testing.assert_allclose(obs, want + [0.0], rtol=1e-6)
        obs, _ = env.reset()
        assert obs[2] == 1.0
        for _ in range(50):
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            if term or trunc:
                break
    with pytest.raises(ValueError, match="obs_scale"):
        gym.make(ENV_ID, obs_scale="metres")


def test_the_changed_signal_is_off_by_default_and_one_step_long() -> None:
    kw = {"change_kind": "abrupt", "change_start_episode": 2, "heading_noise_rad": 0.0}
    _, info = gym.make(ENV_ID, **kw).reset(seed=0)
    assert "dynrl/changed" not in info
    env = gym.make(ENV_ID, change_signal=True, **kw)
    seen = []
    for e in range(4):
        _, info = env.reset(seed=0) if e == 0 else env.reset()
        steps = [env.step(2)[4]["dynrl/changed"] for _ in range(3)]
        seen.append((info["dynrl/changed"], steps))
    # episode 2 is the first with the final wall: its reset and its first step say so
    assert seen == [(False, [False] * 3), (False, [False] * 3), (True, [True, False, False]),
                    (False, [False] * 3)]


def test_the_schedule_argument_and_its_checks() -> None:
    sch = ChangeSchedule("abrupt", start_episode=3)
    a, b = gym.make(ENV_ID, schedule=sch), gym.make(ENV_ID, schedule=sch)
    got = [a.reset(seed=0)[1]["dynrl/episode"], b.reset(seed=1)[1]["dynrl/episode"],
           a.reset()[1]["dynrl/episode"], b.reset()[1]["wall_end_x"]]
    assert got == [0, 1, 2, 500.0] and sch.episode == 3  # one count for both envs
    with pytest.raises(ValueError, match="not both"):
        gym.make(ENV_ID, schedule=sch, change_start_episode=7)
    with pytest.raises(ValueError, match="ChangeSchedule"):
        gym.make(ENV_ID, schedule="shared")


@pytest.mark.parametrize("mode", ["sync", "vector_entry_point"])
def test_vector_sub_envs_own_or_share_the_schedule(mode: str) -> None:
    own = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode=mode, **KW)
    assert own.reset(seed=0)[1]["dynrl/episode"].tolist() == [0, 0, 0]
    assert own.reset(seed=0)[1]["dynrl/episode"].tolist() == [1, 1, 1]  # seeds do not rewind
    sch = ChangeSchedule("extend", 100, 50)
    shared = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode=mode, schedule=sch)
    assert shared.reset(seed=0)[1]["dynrl/episode"].tolist() == [0, 1, 2]
    sch.set_episode(125)
    _, info = shared.reset()
    assert info["dynrl/episode"].tolist() == [125, 126, 127]
    assert info["wall_end_x"].tolist() == [425.0, 428.0, 431.0]
    assert info["dynrl/phase"].tolist() == ["changing"] * 3
    if mode == "vector_entry_point":
        v = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, schedule="shared", **KW)
        assert v.unwrapped.schedule is v.unwrapped.schedules[1]
        assert v.reset(seed=0, options={"episode": 7})[1]["dynrl/episode"].tolist() == [7, 8]
        assert v.reset(options={"rewind": True})[1]["dynrl/episode"].tolist() == [0, 1]
        with pytest.raises(ValueError, match="own"):
            _ = own.unwrapped.schedule
        with pytest.raises(ValueError, match="schedule"):
            gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, schedule="mine")


def test_vector_env_options_match_the_single_env() -> None:
    kw = {"change_kind": "abrupt", "change_start_episode": 1, "max_steps": 20,
          "obs_scale": "symmetric", "obs_wall": True, "change_signal": True}
    n, steps = 2, 45
    actions = np.random.default_rng(0).integers(0, 8, size=(steps, n))
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    assert venv.single_observation_space == gym.make(ENV_ID, **kw).observation_space
    obs, info = venv.reset(seed=3)
    got = [[(obs[i].tolist(), bool(info["dynrl/changed"][i]))] for i in range(n)]
    for t in range(steps):
        obs, _, _, _, info = venv.step(actions[t])
        for i in range(n):
            got[i].append((obs[i].tolist(), bool(info["dynrl/changed"][i])))
    for i in range(n):
        env = gym.make(ENV_ID, **kw).unwrapped
        obs, info = env.reset(seed=3 + i)
        want, done = [(obs.tolist(), info["dynrl/changed"])], False
        for t in range(steps):
            if done:
                obs, info = env.reset()
                done = False
            else:
                obs, _, term, trunc, info = env.step(int(actions[t, i]))
                done = term or trunc
            want.append((obs.tolist(), info["dynrl/changed"]))
        assert got[i] == want
        assert sum(c for _, c in want) == 2  # episode 1's reset and first step


def test_registration_has_max_episode_steps_and_time_limit() -> None:
    spec = gym.spec(ENV_ID)
    for k, v in REGISTER_KWARGS.items():
        assert getattr(spec, k) == v
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == 20_000
    short = gym.make(ENV_ID, max_episode_steps=5)
    assert any(isinstance(w, TimeLimit) for w in _chain(short))
    short.reset(seed=0)
    flags = [short.step(0)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=5)
    venv.reset(seed=0)
    flags = [bool(venv.step(np.zeros(2, dtype=np.int64))[3].all()) for _ in range(5)]
    assert flags == [False] * 4 + [True]


def _chain(env: gym.Env) -> list[gym.Env]:
    out = [env]
    while hasattr(out[-1], "env"):
        out.append(out[-1].env)
    return out

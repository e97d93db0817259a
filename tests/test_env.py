"""The Gymnasium environment."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import PAPER_LAYOUT
from gymnasium.utils.env_checker import check_env

import dynrl_cli  # noqa: F401  (registers the env)


class _RewindOnSeed(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """reset(seed=...) also rewinds the schedule: Gymnasium's checker wants a seeded reset
    to repeat everything, the episode count in ``info`` included."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        if seed is not None:
            options = {**(options or {}), "rewind": True}
        return self.env.reset(seed=seed, options=options)


@pytest.mark.parametrize("kw", [{}, {"obs_scale": "unit", "obs_wall": True},
                                {"obs_scale": "symmetric"}])
def test_check_env(kw: dict) -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", change_start_episode=1, change_duration_episodes=2,
                   **kw)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped")
        check_env(_RewindOnSeed(env.unwrapped), skip_render_check=True)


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


def _pixel(img: np.ndarray, x: float, y: float) -> tuple[int, ...]:
    """The colour at room point (x, y) mm of a 256 px picture of the 500 mm room."""
    n = img.shape[0]
    return tuple(int(c) for c in img[n - 1 - int(y / 500.0 * n), int(x / 500.0 * n)])


def test_render_rgb() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray) and img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert _pixel(img, 450, 50) == (0x2C, 0x6F, 0xBB)  # the agent, blue, at the start
    assert _pixel(img, 470, 470) == (0x9B, 0xE3, 0x9B)  # the goal area, green
    assert _pixel(img, 30, 470) == (255, 255, 255)  # goal_after is not the goal yet
    assert _pixel(img, 250, 150) == (255, 255, 255)
    assert _pixel(img, 200, 250) == (0xC0, 0x39, 0x2B)  # the changing wall, red


def test_render_draws_the_moved_goal_area() -> None:
    env = gym.make("dynrl/DynamicPathPlanning-v0", render_mode="rgb_array", change_kind="goal",
                   change_start_episode=1)
    env.reset(seed=0)
    env.reset()  # episode 1: the goal area is goal_after
    img = env.render()
    assert _pixel(img, 30, 470) == (0x9B, 0xE3, 0x9B)
    assert _pixel(img, 470, 470) == (255, 255, 255)


def test_env_and_engine_make_the_same_episode() -> None:
    # the env and the engine share the world's pieces (free moves, Pymunk, the schedule):
    # Q-learning driven through the env with the engine's random streams makes the engine's
    # first episode step for step and ends with the engine's Q-table, bit for bit
    from dynrl_cli.agents.qlearning import boltzmann_sample, q_learned
    from dynrl_cli.env import DynamicPathPlanningEnv
    from dynrl_cli.experiment.engine import RNG_BLOCK, Engine, WorldSpec, run_streams
    from dynrl_cli.experiment.spec import make_spec
    from dynrl_cli.world.layout import load_layout

    seed = 3
    spec = make_spec("e", seed, {"agent.method": "QL", "episodes": 1}, snapshot_episodes=(0,))
    res = next(iter(Engine(WorldSpec(load_layout(PAPER_LAYOUT)), n_slots=1).run([spec])))
    env = DynamicPathPlanningEnv(PAPER_LAYOUT)
    _, info = env.reset(seed=0)
    choose, noise = run_streams(seed)
    env.np_random = noise  # the heading noise: the engine's noise stream
    a_cfg = spec.agent
    Q = np.full((400, 8), a_cfg.q_init)
    s, steps, unif = info["state"], 0, choose.random(RNG_BLOCK)
    while True:
        if steps % RNG_BLOCK == 0 and steps:
            unif = choose.random(RNG_BLOCK)
        a = boltzmann_sample(Q[s], a_cfg.tau, unif[steps % RNG_BLOCK])
        _, r, term, trunc, info = env.step(a)
        s2 = info["state"]
        Q[s, a] = q_learned(Q[s, a], float(r), Q[s2].max(), term, a_cfg.alpha, a_cfg.gamma)
        s, steps = s2, steps + 1
        if term or trunc:
            break
    assert term and steps == res.steps[0] > 100
    assert np.array_equal(Q, res.snapshot_q[0])

"""Stable-Baselines3 pieces: the native vector env as an SB3 ``VecEnv``
(:class:`NativeVecEnv`), the detection callback (:class:`EntropyDetectionCallback`),
the policy's action probabilities (:func:`policy_probs`) and two reactions
(:class:`BoostExploration`, :class:`ResetOptimizer`).

Needs the ``rl`` extra (Stable-Baselines3 and torch)::

    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    from dynrl_cli.sb3 import NativeVecEnv

    venv = VecMonitor(NativeVecEnv(gym.make_vec("dynrl/DynamicPathPlanning-v0", num_envs=4,
                                                vectorization_mode="vector_entry_point")))
    PPO("MlpPolicy", venv).learn(10_000)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from dynrl_cli.agents.streaming import Detection, EntropyWatch, boltzmann, normalised_entropy
from dynrl_cli.vector_env import DynamicPathPlanningVectorEnv

#: The default temperature of the Boltzmann policy over DQN's Q-values whose entropy is
#: watched (the paper's tau).
DQN_TEMPERATURE = 0.1


class NativeVecEnv(VecEnv):
    """:class:`~dynrl_cli.vector_env.DynamicPathPlanningVectorEnv` as a Stable-Baselines3
    ``VecEnv``.

    SB3's conventions, not Gymnasium's: ``step`` returns ``(obs, rewards, dones, infos)``
    with ``dones = terminated | truncated`` and a list of one ``dict`` per sub-env; a
    sub-env whose episode ended is reset in the same step (its ``infos[i]`` holds
    ``terminal_observation``; every info has ``TimeLimit.truncated``; the returned observation is the
    new episode's first, its reset ``info`` is in ``reset_infos[i]``). ``seed(s)`` then
    ``reset()`` seeds sub-env ``i`` with ``s + i``, as ``DummyVecEnv`` does, so sub-env
    ``i`` makes the trajectory of ``DummyVecEnv`` over single envs (a test checks it).
    ``set_options`` takes one dict for all sub-envs (the native env's ``reset`` options:
    ``episode``, ``rewind``).

    Args:
        venv: the native vector env (what ``gym.make_vec(...,
            vectorization_mode="vector_entry_point")`` returns).
    """

    def __init__(self, venv: DynamicPathPlanningVectorEnv) -> None:
        native = getattr(venv, "unwrapped", venv)
        if not isinstance(native, DynamicPathPlanningVectorEnv):
            raise ValueError(f"NativeVecEnv: needs a DynamicPathPlanningVectorEnv, got "
                             f"{type(venv).__name__}")
        if native is not venv:
            raise ValueError("NativeVecEnv: give the native vector env itself, without "
                             "Gymnasium vector wrappers (wrap the NativeVecEnv in SB3's instead)")
        self.venv = native
        super().__init__(native.num_envs, native.single_observation_space,
                         native.single_action_space)
        self._actions: np.ndarray | None = None

    # -- reset and step -------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options else {}
        if any(o != options for o in self._options):
            raise ValueError("NativeVecEnv: set_options takes one dict for all sub-envs")
        obs, info = self.venv.reset(seed=seeds, options=dict(options) or None)
        self.reset_infos = self._split(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("NativeVecEnv: step_wait() without step_async()")
        acts, self._actions = self._actions, None
        obs, rewards, term, trunc, info = self.venv.step(acts.reshape(self.num_envs).astype(np.int64))
        dones = term | trunc
        infos = self._split(info)
        cut = (trunc & ~term).tolist()
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = cut[i]
        if dones.any():
            ended = [int(j) for j in np.flatnonzero(dones)]
            for j in ended:
                infos[j]["terminal_observation"] = obs[j].copy()
            new_obs, new_info = self.venv.reset(options={"reset_mask": dones})
            obs[dones] = new_obs[dones]
            fresh = self._split(new_info)
            for j in ended:
                self.reset_infos[j] = fresh[j]
        return obs, rewards.astype(np.float32), dones, infos

    def _split(self, info: dict[str, Any]) -> list[dict[str, Any]]:
        """The vector info's arrays as one dict per sub-env (the ``_key`` masks dropped)."""
        keys = [k for k in info if not k.startswith("_")]
        cols = {k: info[k].tolist() for k in keys}
        return [{k: cols[k][i] for k in keys} for i in range(self.num_envs)]

    # -- the rest of the VecEnv interface -------------------------------------------------

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        imgs = self.venv.render()
        return list(imgs) if imgs is not None else [None] * self.num_envs

    def _all(self, indices: VecEnvIndices) -> Iterable[int]:
        return self._get_indices(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the vector env, once per index (the sub-envs share it)."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._all(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if indices is not None and sorted(self._all(indices)) != list(range(self.num_envs)):
            raise ValueError("NativeVecEnv: the sub-envs share their attributes: set_attr sets "
                             "them for all (indices=None)")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        method: Callable[..., Any] = getattr(self.venv, method_name)
        result = method(*method_args, **method_kwargs)
        return [result for _ in self._all(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._all(indices)]


# ------------------------------------------------------------------ the policy's entropy


def policy_probs(model: Any, temperature: float = DQN_TEMPERATURE) -> Callable[[np.ndarray], np.ndarray]:
    """A function from a batch of observations (n, ...) to the model's action
    probabilities (n, A) on a ``Discrete`` action space.

    For a model with a Q-network (DQN: ``model.q_net``) the Boltzmann (softmax) policy
    of its Q-values at ``temperature`` (DQN acts epsilon-greedily; this is the policy
    whose entropy says how sure the Q-values are); for an actor-critic (PPO, A2C) the
    policy's own action distribution.
    """
    if not temperature > 0:
        raise ValueError(f"policy_probs: temperature must be > 0, got {temperature!r}")
    q_net = getattr(model, "q_net", None)

    def probs(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            t, _ = model.policy.obs_to_tensor(obs)
            if q_net is not None:
                return boltzmann(q_net(t).cpu().numpy(), temperature)
            dist = model.policy.get_distribution(t)
            return dist.distribution.probs.cpu().numpy()

    return probs


class EntropyDetectionCallback(BaseCallback):
    """Watches a Stable-Baselines3 agent's policy entropy with a change detector.

    On every step, for each sub-env, the normalised entropy (in [0, 1]) of the policy
    (:func:`policy_probs`: DQN's Boltzmann policy at ``temperature``, PPO's action
    distribution) in the state the agent acted in goes to the detector of that state's
    cell (``per="cell"``, the env's ``info["state"]``; as the paper) or to one detector
    for the whole policy (``per="policy"``). ``sample="greedy"`` (the paper) feeds only
    the steps whose action was the policy's most likely one, ``"all"`` every step. On a
    detection the reaction is called with a :class:`~dynrl_cli.agents.streaming.Detection`
    (``agent`` is the model); all detections are in ``self.watch.detections``.

    Args:
        detector: a name of :mod:`dynrl_cli.agents.registry` ("macd", the paper's
            entropy-MACD with its defaults; "page_hinkley"; "adwin"; a user's) or a
            callable returning a new detector.
        per: "cell" or "policy".
        reaction: a registered name ("boost_exploration", "reset_optimizer", a user's),
            a callable taking a Detection, or None (only record).
        temperature: of the Boltzmann policy over Q-values (models with a ``q_net``).
        sample: "greedy" or "all".
        detector_kwargs, reaction_kwargs: for the registered factories.
    """

    def __init__(self, detector: str | Callable[[], Any] = "macd", per: str = "cell",
                 reaction: str | Callable[[Detection], Any] | None = None,
                 temperature: float = DQN_TEMPERATURE, sample: str = "greedy",
                 detector_kwargs: dict[str, Any] | None = None,
                 reaction_kwargs: dict[str, Any] | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        if sample not in ("greedy", "all"):
            raise ValueError(f"EntropyDetectionCallback: sample must be 'greedy' or 'all', got {sample!r}")
        self.watch = EntropyWatch(detector, per, reaction, dict(detector_kwargs or {}),
                                  dict(reaction_kwargs or {}))
        self.temperature = float(temperature)
        self.sample = sample
        self._probs: Callable[[np.ndarray], np.ndarray] | None = None
        self._prev_obs: np.ndarray | None = None
        self._prev_cells: list[int | None] = []
        self._start_cell: int | None = None
        self._episodes = 0

    def _init_callback(self) -> None:
        self._probs = policy_probs(self.model, self.temperature)

    def _on_step(self) -> bool:
        assert self._probs is not None
        new_obs, dones, infos = self.locals["new_obs"], self.locals["dones"], self.locals["infos"]
        n = len(infos)
        if self._prev_obs is not None:
            p = self._probs(self._prev_obs)  # the states the agent acted in on this step
            h = normalised_entropy(p)
            acts = np.asarray(self.locals["actions"]).reshape(n)
            greedy = acts == p.argmax(axis=-1)
            for i in range(n):
                if self.sample == "greedy" and not greedy[i]:
                    continue
                ep = infos[i].get("dynrl/episode", self._episodes)
                self.watch.feed(float(h[i]), self._prev_cells[i], self.num_timesteps, int(ep),
                                agent=self.model, env_index=i)
        self._episodes += int(np.sum(dones))
        self._prev_obs = np.array(new_obs, copy=True)
        self._prev_cells = [self._cell_after(info, bool(d)) for info, d in zip(infos, dones, strict=True)]
        return True

    def _cell_after(self, info: dict[str, Any], done: bool) -> int | None:
        """The cell of the state the next step acts in: the step's end, or after an
        episode ended the start cell of the env."""
        if self.watch.per == "policy":
            return None
        if not done:
            if "state" not in info:
                raise ValueError("EntropyDetectionCallback: per='cell' needs the env's "
                                 "info['state'] (a state cell); use per='policy'")
            return int(info["state"])
        if self._start_cell is None:
            self._start_cell = int(self.training_env.get_attr("start_state")[0])
        return self._start_cell


# ------------------------------------------------------------------------ reactions


class _BoostedSchedule:
    """DQN's exploration schedule with a boost: at least ``epsilon`` right after a boost,
    falling linearly to the model's own schedule over ``steps`` steps."""

    def __init__(self, base: Callable[[float], float], model: Any) -> None:
        self.base, self.model = base, model
        self.epsilon, self.steps, self.until = 0.0, 1, -1

    def boost(self, epsilon: float, steps: int) -> None:
        self.epsilon, self.steps = epsilon, steps
        self.until = int(self.model.num_timesteps) + steps

    def __call__(self, progress_remaining: float) -> float:
        eps = float(self.base(progress_remaining))
        left = self.until - int(self.model.num_timesteps)
        if left > 0:
            eps = max(eps, self.epsilon * left / self.steps)
        return eps


class BoostExploration:
    """A reaction for DQN: on a detection, epsilon becomes ``epsilon`` and falls back
    linearly to the model's own schedule over ``steps`` steps (a new detection starts
    the boost again)."""

    def __init__(self, epsilon: float = 0.5, steps: int = 2000) -> None:
        if not 0 < epsilon <= 1 or steps < 1:
            raise ValueError("BoostExploration: need 0 < epsilon <= 1 and steps >= 1")
        self.epsilon, self.steps = float(epsilon), int(steps)

    def __call__(self, event: Detection) -> None:
        model = event.agent
        sched = getattr(model, "exploration_schedule", None)
        if sched is None:
            raise ValueError("BoostExploration: the model has no exploration_schedule (DQN has)")
        if not isinstance(sched, _BoostedSchedule):
            sched = _BoostedSchedule(sched, model)
            model.exploration_schedule = sched
        sched.boost(self.epsilon, self.steps)


class ResetOptimizer:
    """A reaction for any SB3 model: forget the optimiser's state (Adam's moment
    estimates), so the next updates are not steered by the gradients of before the
    change."""

    def __call__(self, event: Detection) -> None:
        event.agent.policy.optimizer.state.clear()

"""Stable-Baselines3 pieces: the native vector env as an SB3 ``VecEnv``, and the
detection callback (:class:`EntropyDetectionCallback`).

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
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from dynrl_cli.vector_env import DynamicPathPlanningVectorEnv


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
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i].copy()
            new_obs, new_info = self.venv.reset(options={"reset_mask": dones})
            obs[dones] = new_obs[dones]
            for i, d in zip(np.flatnonzero(dones), (self._split(new_info)[j] for j in np.flatnonzero(dones)),
                            strict=True):
                self.reset_infos[i] = d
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

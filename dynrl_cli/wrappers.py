"""A Gymnasium wrapper that watches any agent's policy entropy with a change detector.

The agent's policy is given as a function ``probs(obs_batch) -> action probabilities``
(:func:`dynrl_cli.sb3.policy_probs` makes one for a Stable-Baselines3 model; for a
tabular agent, the Boltzmann policy of its Q-table row). Each ``step(action)`` first
feeds the entropy of the policy in the current state to the detector, then steps the env.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from dynrl_cli.agents.streaming import Detection, EntropyWatch, normalised_entropy


class EntropyDetectionWrapper(gym.Wrapper[Any, Any, Any, Any]):
    """Feeds a detector the policy entropy on the states the agent visits; calls a
    reaction on a detection and says so in ``info["dynrl/detected"]``.

    Args:
        env: the env (its ``info["state"]`` is the state cell for ``per="cell"``).
        probs: observations (n, ...) -> action probabilities (n, A) of the agent's policy
            now (called once per step with the current observation).
        detector, per, reaction, detector_kwargs, reaction_kwargs: as
            :class:`~dynrl_cli.agents.streaming.EntropyWatch` ("macd": the paper's
            detector with its defaults).
        sample: "greedy" (feed only steps whose action is the policy's most likely, as
            the paper) or "all".
        agent: passed to the reaction in ``Detection.agent``.

    ``self.watch.detections`` lists the detections (``step``: this wrapper's step count;
    ``episode``: the env's ``info["dynrl/episode"]`` if it has one).
    """

    def __init__(self, env: gym.Env[Any, Any], probs: Callable[[np.ndarray], np.ndarray],
                 detector: str | Callable[[], Any] = "macd", per: str = "cell",
                 reaction: str | Callable[[Detection], Any] | None = None,
                 sample: str = "greedy", agent: Any = None,
                 detector_kwargs: dict[str, Any] | None = None,
                 reaction_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(env)
        if sample not in ("greedy", "all"):
            raise ValueError(f"EntropyDetectionWrapper: sample must be 'greedy' or 'all', got {sample!r}")
        self.watch = EntropyWatch(detector, per, reaction, dict(detector_kwargs or {}),
                                  dict(reaction_kwargs or {}))
        self.probs, self.sample, self.agent = probs, sample, agent
        self._obs: Any = None
        self._cell: int | None = None
        self._episode = 0
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs, self._cell = obs, self._cell_of(info)
        self._episode = int(info.get("dynrl/episode", self._episode + (self._steps > 0)))
        return obs, info

    def _cell_of(self, info: dict[str, Any]) -> int | None:
        if self.watch.per == "policy":
            return None
        if "state" not in info:
            raise ValueError("EntropyDetectionWrapper: per='cell' needs the env's info['state']; "
                             "use per='policy'")
        return int(info["state"])

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        p = np.asarray(self.probs(np.asarray(self._obs)[None]))[0]
        event = None
        if self.sample == "all" or int(action) == int(np.argmax(p)):
            event = self.watch.feed(float(normalised_entropy(p)), self._cell, self._steps,
                                    self._episode, agent=self.agent)
        self._steps += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._obs, self._cell = obs, self._cell_of(info)
        info = dict(info)
        info["dynrl/detected"] = event is not None
        return obs, reward, terminated, truncated, info

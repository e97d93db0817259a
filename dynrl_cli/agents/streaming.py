"""Streaming change detectors in river's style, and the watch that feeds them an agent's
policy entropy.

The detectors (:class:`EntropyMacd`, :class:`PageHinkley`, :class:`Adwin`) follow
river's ``DriftDetector`` interface: parameters in the constructor (the defaults are the
paper's for the MACD, river's for the others), ``update(x)`` feeds one value and returns
the detector, ``drift_detected`` says whether that value completed a detection. They
work on one stream; :class:`EntropyWatch` keeps one per state cell (or one for the whole
policy).

- :class:`EntropyMacd` is the paper's detector (section 3) written out in Python: the
  kernel's compiled :func:`~dynrl_cli.agents.detector.macd_update` and this class give
  the same detections on the same stream (a test checks it).
- :class:`PageHinkley` is river's ``PageHinkley`` (the same test and defaults; the batch
  engine's compiled port, :func:`~dynrl_cli.agents.rivals.ph_update`, underneath).
- :class:`Adwin` is river's ``ADWIN`` plus a ``direction``: with ``"up"`` (the batch
  engine's default for entropy) only a cut to a higher recent mean counts as a
  detection, where river's counts both; ``"both"`` is river's.

river itself is not needed; its detectors work with :class:`EntropyWatch` too (its
``update`` returns None, which the watch does not use).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynrl_cli.agents.registry import make_detector


class EntropyMacd:
    """The paper's entropy-MACD detector on one stream of entropy samples.

    Every ``theta_t``-th sample (or the mean of the ``theta_t``, ``feed="mean"``) updates
    two EMAs (``k = 2 / (n + 1)``; the first update sets both to the value); ``macd =
    EMA_short - EMA_long``; the signal line is the mean of the last ``signal`` MACD values
    (``signal_kind="ema"``: an EMA of them). A detection is an upward cross of the signal
    line by a negative MACD that rose by more than ``theta_m`` since the previous MACD
    value. With ``reset_history`` the history is forgotten after a detection.

    Example:
        >>> det = EntropyMacd()
        >>> any(det.update(0.9).drift_detected for _ in range(200))
        False
    """

    def __init__(self, theta_t: int = 5, theta_m: float = 0.01, ema_short: int = 12,
                 ema_long: int = 26, signal: int = 9, signal_kind: str = "sma",
                 feed: str = "latest", reset_history: bool = False) -> None:
        if isinstance(theta_t, bool) or not isinstance(theta_t, int) or theta_t < 1:
            raise ValueError(f"EntropyMacd: theta_t must be an integer >= 1, got {theta_t!r}")
        if not theta_m >= 0:
            raise ValueError(f"EntropyMacd: theta_m must be >= 0, got {theta_m!r}")
        if not 1 <= ema_short < ema_long:
            raise ValueError(f"EntropyMacd: need 1 <= ema_short < ema_long, got {ema_short}, {ema_long}")
        if signal < 1:
            raise ValueError(f"EntropyMacd: signal must be >= 1, got {signal!r}")
        if signal_kind not in ("sma", "ema"):
            raise ValueError(f"EntropyMacd: signal_kind must be 'sma' or 'ema', got {signal_kind!r}")
        if feed not in ("latest", "mean"):
            raise ValueError(f"EntropyMacd: feed must be 'latest' or 'mean', got {feed!r}")
        self.theta_t, self.theta_m = theta_t, float(theta_m)
        self.ema_short, self.ema_long, self.signal = ema_short, ema_long, signal
        self.signal_kind, self.feed, self.reset_history = signal_kind, feed, reset_history
        self._forget()

    def _forget(self) -> None:
        self._n_samples = 0
        self._sum = 0.0
        self._ema_s = self._ema_l = 0.0
        self._macds: list[float] = []  # the last `signal` MACD values
        self.n_macd = 0  #: how many MACD values exist
        self.macd = 0.0  #: the latest MACD value (0 before the first)
        self.signal_value = 0.0  #: the latest signal value (0 before it exists)
        self._below = False
        self.drift_detected = False

    def update(self, x: float) -> EntropyMacd:
        """Feed one entropy sample; ``drift_detected`` then says whether it detected."""
        self.drift_detected = False
        self._n_samples += 1
        self._sum += x
        if self._n_samples < self.theta_t:
            return self
        v = self._sum / self._n_samples if self.feed == "mean" else float(x)
        self._n_samples, self._sum = 0, 0.0
        if self.n_macd == 0:
            self._ema_s = self._ema_l = v
        else:
            ks, kl = 2.0 / (self.ema_short + 1), 2.0 / (self.ema_long + 1)
            self._ema_s = (1.0 - ks) * self._ema_s + ks * v
            self._ema_l = (1.0 - kl) * self._ema_l + kl * v
        prev = self.macd
        macd = self._ema_s - self._ema_l
        self.n_macd += 1
        self._macds = (self._macds + [macd])[-self.signal:]
        have_signal = self.n_macd >= self.signal
        if self.signal_kind == "ema":
            k = 2.0 / (self.signal + 1.0)
            self.signal_value = macd if self.n_macd == 1 else (1 - k) * self.signal_value + k * macd
        elif have_signal:
            self.signal_value = sum(self._macds) / self.signal
        if have_signal:
            self.drift_detected = (self._below and self.signal_value < macd < 0.0
                                   and macd - prev > self.theta_m)
            self._below = macd < self.signal_value
        else:
            self._below = False
        self.macd = macd
        if self.drift_detected and self.reset_history:
            self._forget()
            self.drift_detected = True
        return self


class PageHinkley:
    """river's Page-Hinkley test (the same defaults); ``update`` returns the detector.

    As in river, the update after a detection starts the test afresh."""

    def __init__(self, min_instances: int = 30, delta: float = 0.005, threshold: float = 50.0,
                 alpha: float = 1 - 0.0001, mode: str = "both") -> None:
        from dynrl_cli.agents import rivals

        self._impl = rivals.PageHinkley(min_instances, delta, threshold, alpha, mode)
        self.min_instances, self.delta, self.threshold = min_instances, delta, threshold
        self.alpha, self.mode = alpha, mode
        self.drift_detected = False

    def update(self, x: float) -> PageHinkley:
        self.drift_detected = self._impl.update(x)
        return self


class Adwin:
    """river's ADWIN (the same defaults) with a ``direction``: "both" is river's, "up"
    counts only a cut to a higher recent mean (a rise of the entropy) as a detection.
    ``update`` returns the detector; ``width`` is the window's length."""

    def __init__(self, delta: float = 0.002, clock: int = 32, min_window_length: int = 5,
                 grace_period: int = 10, direction: str = "both") -> None:
        from dynrl_cli.agents import rivals

        if direction not in ("up", "both"):
            raise ValueError(f"Adwin: direction must be 'up' or 'both', got {direction!r}")
        self._impl = rivals.Adwin(delta, clock, min_window_length, grace_period)
        self.delta, self.clock = delta, clock
        self.min_window_length, self.grace_period = min_window_length, grace_period
        self.direction = direction
        self.drift_detected = False

    def update(self, x: float) -> Adwin:
        self._impl.update(x)
        d = self._impl.direction
        self.drift_detected = d > 0 if self.direction == "up" else d != 0
        return self

    @property
    def width(self) -> int:
        return self._impl.width


# -------------------------------------------------------------------------- the watch


def normalised_entropy(probs: np.ndarray) -> np.ndarray:
    """Entropy of each row of action probabilities ``probs`` (..., A), divided by ln A:
    in [0, 1], the scale the batch engine's detector is fed by default."""
    p = np.asarray(probs, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.where(p > 0, p * np.log(p), 0.0).sum(axis=-1)
    return h / math.log(p.shape[-1])


def boltzmann(q: np.ndarray, temperature: float) -> np.ndarray:
    """The Boltzmann (softmax) policy of Q-values ``q`` (..., A) at ``temperature``."""
    z = np.asarray(q, dtype=np.float64) / temperature
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


@dataclass
class Detection:
    """One detection: when (``step``: the agent's step count; ``episode``: the env's
    schedule episode if its info says, else the episodes ended so far), where (``cell``:
    the state cell, or None when the whole policy is watched), the entropy sample that
    completed it, and ``agent`` (the Stable-Baselines3 model for the callback, what the
    wrapper was given otherwise)."""

    step: int
    episode: int
    cell: int | None
    entropy: float
    agent: Any = None
    env_index: int = 0


@dataclass
class EntropyWatch:
    """Feeds a detector the policy entropy on visited states and calls a reaction.

    Args:
        detector: a registered name (:mod:`dynrl_cli.agents.registry`: "macd",
            "page_hinkley", "adwin" or a user's) or a callable returning a fresh detector.
        per: "cell" (one detector per state cell, as the paper) or "policy" (one for all
            the samples).
        reaction: a registered name, or a callable taking a :class:`Detection` (None:
            only record the detections).
        detector_kwargs, reaction_kwargs: passed to the registered factories.
    """

    detector: str | Callable[[], Any] = "macd"
    per: str = "cell"
    reaction: str | Callable[[Detection], Any] | None = None
    detector_kwargs: dict[str, Any] = field(default_factory=dict)
    reaction_kwargs: dict[str, Any] = field(default_factory=dict)
    detections: list[Detection] = field(default_factory=list, init=False)
    samples: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        from dynrl_cli.agents.registry import make_reaction

        if self.per not in ("cell", "policy"):
            raise ValueError(f"per must be 'cell' or 'policy', got {self.per!r}")
        if isinstance(self.detector, str):
            name, kw = self.detector, dict(self.detector_kwargs)
            make_detector(name, **kw)  # fail now on a bad name or argument
            self._new: Callable[[], Any] = lambda: make_detector(name, **kw)
        elif callable(self.detector):
            self._new = self.detector
        else:
            raise ValueError(f"detector must be a name or a callable, got {self.detector!r}")
        if isinstance(self.reaction, str):
            self._react: Callable[[Detection], Any] | None = make_reaction(
                self.reaction, **self.reaction_kwargs)
        elif self.reaction is None or callable(self.reaction):
            self._react = self.reaction
        else:
            raise ValueError(f"reaction must be a name, a callable or None, got {self.reaction!r}")
        self._detectors: dict[int | None, Any] = {}

    def feed(self, entropy: float, cell: int | None, step: int, episode: int,
             agent: Any = None, env_index: int = 0) -> Detection | None:
        """One entropy sample of a visited state; on a detection, record it, call the
        reaction and return it."""
        key = cell if self.per == "cell" else None
        det = self._detectors.get(key)
        if det is None:
            det = self._detectors[key] = self._new()
        self.samples += 1
        det.update(float(entropy))
        if not det.drift_detected:
            return None
        event = Detection(step, episode, key, float(entropy), agent, env_index)
        self.detections.append(event)
        if self._react is not None:
            self._react(event)
        return event

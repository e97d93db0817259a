"""The paper's change detector: per-state policy entropy through a MACD indicator.

The paper's section 3. Per state s, on every greedy step the entropy ``H_D+(s)`` is sampled
after the Q update. Every ``theta_t``-th sample updates two EMAs of it
(``k = 2 / (n + 1)``, the first update sets both to the sample); ``MACD = EMA_short -
EMA_long``; the signal is the simple mean of the last ``signal`` MACD values (or an
EMA of them, as an option). A detection is an upward cross of the signal by a
negative MACD that rose by more than ``theta_m`` since the previous MACD value.

The signal exists once ``signal`` MACD values exist, and a cross needs a signal at
both updates, so the earliest possible detection is at the ``signal + 1``-th MACD
value of the state.

The state lives in plain arrays so the batch engine can keep it for every slot and
state; :func:`macd_update` is the single implementation, and
:class:`MacdDetector` wraps it for one agent (river-style: parameters checked in the
constructor and public, running state private, ``update`` then ``drift_detected``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

# float state columns
DF_EMA_S, DF_EMA_L, DF_MACD_PREV, DF_SIG, DF_SAMPSUM, DF_MACD = 0, 1, 2, 3, 4, 5
N_DF = 6
# int state columns
DI_NSAMP, DI_NMACD, DI_BELOW = 0, 1, 2
N_DI = 3

SIGNAL_SMA, SIGNAL_EMA = 0, 1
FEED_LATEST, FEED_MEAN = 0, 1


@nb.njit(cache=True)
def macd_update(dfl: np.ndarray, dint: np.ndarray, ring: np.ndarray, h: float,
                theta_t: int, theta_m: float, k_short: float, k_long: float,
                sig_len: int, signal_kind: int, feed: int, reset_history: bool) -> bool:
    """Feed one entropy sample ``h`` of one state; return True on a detection.

    Args:
        dfl: float state of the state, shape (N_DF,), updated in place.
        dint: int state, shape (N_DI,), updated in place.
        ring: the last MACD values, shape (>= sig_len,), updated in place.
        h: the entropy sample H_D+(s).
        theta_t: EMAs are updated once every theta_t samples.
        theta_m: minimum rise of MACD since its previous value.
        k_short, k_long: EMA smoothing constants 2 / (n + 1).
        sig_len: theta_MACD, the length of the signal line.
        signal_kind: SIGNAL_SMA (paper) or SIGNAL_EMA.
        feed: FEED_LATEST (the theta_t-th sample, the default) or FEED_MEAN (the mean of the
            theta_t samples).
        reset_history: on detection, forget this state's EMA/MACD history.
    """
    dint[DI_NSAMP] += 1
    dfl[DF_SAMPSUM] += h
    if dint[DI_NSAMP] < theta_t:
        return False
    x = dfl[DF_SAMPSUM] / dint[DI_NSAMP] if feed == FEED_MEAN else h
    dint[DI_NSAMP] = 0
    dfl[DF_SAMPSUM] = 0.0
    n = dint[DI_NMACD]
    if n == 0:
        dfl[DF_EMA_S] = x
        dfl[DF_EMA_L] = x
    else:
        dfl[DF_EMA_S] = (1.0 - k_short) * dfl[DF_EMA_S] + k_short * x
        dfl[DF_EMA_L] = (1.0 - k_long) * dfl[DF_EMA_L] + k_long * x
    macd = dfl[DF_EMA_S] - dfl[DF_EMA_L]
    ring[n % sig_len] = macd
    n += 1
    dint[DI_NMACD] = n
    if signal_kind == SIGNAL_EMA:
        k_sig = 2.0 / (sig_len + 1.0)
        if n == 1:
            dfl[DF_SIG] = macd
        else:
            dfl[DF_SIG] = (1.0 - k_sig) * dfl[DF_SIG] + k_sig * macd
        sig = dfl[DF_SIG]
    else:
        sig = 0.0
        if n >= sig_len:
            for i in range(sig_len):
                sig += ring[i]
            sig /= sig_len
            dfl[DF_SIG] = sig
    detected = False
    if n >= sig_len:
        if (dint[DI_BELOW] == 1 and macd > sig and macd < 0.0
                and macd - dfl[DF_MACD_PREV] > theta_m):
            detected = True
        dint[DI_BELOW] = 1 if macd < sig else 0
    else:
        dint[DI_BELOW] = 0
    dfl[DF_MACD_PREV] = macd
    dfl[DF_MACD] = macd
    if detected and reset_history:
        dfl[:] = 0.0
        dint[:] = 0
        ring[:] = 0.0
    return detected


class MacdDetector:
    """Entropy-MACD change detector over ``n_states`` independent states.

    Example:
        >>> det = MacdDetector(n_states=1)
        >>> for h in [0.9] * 200:
        ...     _ = det.update(0, h)
        >>> det.drift_detected
        False
    """

    def __init__(self, n_states: int = 1, theta_t: int = 5, theta_m: float = 0.01,
                 ema_short: int = 12, ema_long: int = 26, signal: int = 9,
                 signal_kind: str = "sma", feed: str = "latest",
                 reset_history: bool = False) -> None:
        if n_states < 1:
            raise ValueError(f"n_states must be >= 1, got {n_states}")
        if theta_t < 1:
            raise ValueError(f"theta_t must be >= 1, got {theta_t}")
        if theta_m < 0:
            raise ValueError(f"theta_m must be >= 0, got {theta_m}")
        if not 1 <= ema_short < ema_long:
            raise ValueError(f"need 1 <= ema_short < ema_long, got {ema_short}, {ema_long}")
        if signal < 1:
            raise ValueError(f"signal must be >= 1, got {signal}")
        if signal_kind not in ("sma", "ema"):
            raise ValueError(f"signal_kind must be 'sma' or 'ema', got {signal_kind!r}")
        if feed not in ("latest", "mean"):
            raise ValueError(f"feed must be 'latest' or 'mean', got {feed!r}")
        self.n_states = n_states
        self.theta_t = theta_t
        self.theta_m = theta_m
        self.ema_short = ema_short
        self.ema_long = ema_long
        self.signal = signal
        self.signal_kind = signal_kind
        self.feed = feed
        self.reset_history = reset_history
        self._dfl = np.zeros((n_states, N_DF))
        self._dint = np.zeros((n_states, N_DI), dtype=np.int64)
        self._ring = np.zeros((n_states, signal))
        self._detected = False

    def update(self, state: int, h: float) -> bool:
        """Feed the entropy sample ``h`` of ``state``; return whether it detected."""
        self._detected = bool(macd_update(
            self._dfl[state], self._dint[state], self._ring[state], float(h),
            self.theta_t, self.theta_m, 2.0 / (self.ema_short + 1), 2.0 / (self.ema_long + 1),
            self.signal, SIGNAL_SMA if self.signal_kind == "sma" else SIGNAL_EMA,
            FEED_LATEST if self.feed == "latest" else FEED_MEAN, self.reset_history,
        ))
        return self._detected

    @property
    def drift_detected(self) -> bool:
        """Whether the last :meth:`update` detected a change."""
        return self._detected

    def macd(self, state: int) -> float:
        """The latest MACD value of ``state`` (0 before the first)."""
        return float(self._dfl[state, DF_MACD])

    def signal_value(self, state: int) -> float:
        """The latest signal value of ``state`` (0 before it exists)."""
        return float(self._dfl[state, DF_SIG])

    def n_macd(self, state: int) -> int:
        """How many MACD values ``state`` has."""
        return int(self._dint[state, DI_NMACD])

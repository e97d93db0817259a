"""Rival change detectors on the same per-state entropy signal: Page-Hinkley and ADWIN.

Both are compiled ports of river's detectors (``river.drift.PageHinkley`` and
``river.drift.ADWIN``), so the batch engine can run them per slot and state; the tests
compare their detection points with river's on seeded streams. As in river, the update
after a detection first resets the detector.

Page-Hinkley state per state (float array, ``N_PH`` columns) and ADWIN state (scalars
plus bucket rows ``tot``/``var`` of shape (ROWS, MAX_BUCKETS + 1) and ``cur`` (ROWS,)).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# ---------------------------------------------------------------- Page-Hinkley
PH_N, PH_MEAN, PH_SUM_INC, PH_SUM_DEC, PH_MIN_INC, PH_MAX_DEC, PH_LAST = range(7)
N_PH = 7
PH_UP, PH_DOWN, PH_BOTH = 0, 1, 2


@nb.njit(cache=True)
def ph_reset(st: np.ndarray) -> None:
    st[PH_N] = 0.0
    st[PH_MEAN] = 0.0
    st[PH_SUM_INC] = 0.0
    st[PH_SUM_DEC] = 0.0
    st[PH_MIN_INC] = np.inf
    st[PH_MAX_DEC] = -1.0
    st[PH_LAST] = 0.0


@nb.njit(cache=True)
def ph_update(st: np.ndarray, x: float, min_instances: int, delta: float, threshold: float,
              alpha: float, mode: int) -> bool:
    """One sample into a Page-Hinkley test (river's ``PageHinkley.update``)."""
    # reset after a detection (as river does), and on first use of a zeroed state
    if st[PH_LAST] == 1.0 or (st[PH_N] == 0.0 and st[PH_MIN_INC] == 0.0):
        ph_reset(st)
    st[PH_N] += 1.0
    st[PH_MEAN] += (1.0 / st[PH_N]) * (x - st[PH_MEAN])
    dev = x - st[PH_MEAN]
    st[PH_SUM_INC] = alpha * st[PH_SUM_INC] + dev - delta
    st[PH_SUM_DEC] = alpha * st[PH_SUM_DEC] + dev + delta
    if st[PH_SUM_INC] < st[PH_MIN_INC]:
        st[PH_MIN_INC] = st[PH_SUM_INC]
    if st[PH_SUM_DEC] > st[PH_MAX_DEC]:
        st[PH_MAX_DEC] = st[PH_SUM_DEC]
    hit = False
    if st[PH_N] >= min_instances:
        inc = st[PH_SUM_INC] - st[PH_MIN_INC]
        dec = st[PH_MAX_DEC] - st[PH_SUM_DEC]
        if mode == PH_UP:
            hit = inc > threshold
        elif mode == PH_DOWN:
            hit = dec > threshold
        else:
            hit = inc > threshold or dec > threshold
    st[PH_LAST] = 1.0 if hit else 0.0
    return hit


# ---------------------------------------------------------------- ADWIN
MAX_BUCKETS = 5
ADWIN_ROWS = 24  # bucket rows: row r holds buckets of 2**r samples (room for > 8e7 samples)
AD_TOTAL, AD_VAR, AD_WIDTH, AD_TICK, AD_ROWS, AD_LAST = range(6)
N_AD = 6


@nb.njit(cache=True)
def adwin_reset(sc: np.ndarray, tot: np.ndarray, var: np.ndarray, cur: np.ndarray) -> None:
    sc[:] = 0.0
    sc[AD_ROWS] = 1.0
    tot[:] = 0.0
    var[:] = 0.0
    cur[:] = 0


@nb.njit(cache=True)
def _row_pop_front(tot: np.ndarray, var: np.ndarray, cur: np.ndarray, r: int, k: int) -> None:
    m = tot.shape[1]
    for i in range(k, m):
        tot[r, i - k] = tot[r, i]
        var[r, i - k] = var[r, i]
    for i in range(m - k, m):
        tot[r, i] = 0.0
        var[r, i] = 0.0
    cur[r] -= k


@nb.njit(cache=True)
def _compress(sc: np.ndarray, tot: np.ndarray, var: np.ndarray, cur: np.ndarray) -> None:
    idx = 0
    while idx < int(sc[AD_ROWS]):
        if cur[idx] != MAX_BUCKETS + 1:
            break
        if idx + 1 >= int(sc[AD_ROWS]):
            sc[AD_ROWS] += 1.0
        n1 = 2.0 ** idx
        mu1 = tot[idx, 0] / n1
        mu2 = tot[idx, 1] / n1
        total12 = tot[idx, 0] + tot[idx, 1]
        temp = n1 * 0.5 * (mu1 - mu2) * (mu1 - mu2)
        v12 = var[idx, 0] + var[idx, 1] + temp
        j = cur[idx + 1]
        tot[idx + 1, j] = total12
        var[idx + 1, j] = v12
        cur[idx + 1] = j + 1
        _row_pop_front(tot, var, cur, idx, 2)
        if cur[idx + 1] <= MAX_BUCKETS:
            break
        idx += 1


@nb.njit(cache=True)
def _delete_oldest(sc: np.ndarray, tot: np.ndarray, var: np.ndarray, cur: np.ndarray) -> float:
    r = int(sc[AD_ROWS]) - 1
    n = 2.0 ** r
    u = tot[r, 0]
    mu = u / n
    v = var[r, 0]
    sc[AD_WIDTH] -= n
    sc[AD_TOTAL] -= u
    mu_w = sc[AD_TOTAL] / sc[AD_WIDTH]
    sc[AD_VAR] -= v + n * sc[AD_WIDTH] * (mu - mu_w) * (mu - mu_w) / (n + sc[AD_WIDTH])
    _row_pop_front(tot, var, cur, r, 1)
    if cur[r] == 0:
        sc[AD_ROWS] -= 1.0
    return n


@nb.njit(cache=True)
def _evaluate_cut(sc: np.ndarray, n0: float, n1: float, delta_mean: float, delta: float,
                  min_len: int) -> bool:
    width = sc[AD_WIDTH]
    delta_prime = math.log(2.0 * math.log(width) / delta)
    m_recip = 1.0 / (n0 - min_len + 1) + 1.0 / (n1 - min_len + 1)
    epsilon = (math.sqrt(2.0 * m_recip * (sc[AD_VAR] / width) * delta_prime)
               + 2.0 / 3.0 * delta_prime * m_recip)
    return abs(delta_mean) > epsilon


@nb.njit(cache=True)
def adwin_update(sc: np.ndarray, tot: np.ndarray, var: np.ndarray, cur: np.ndarray, x: float,
                 delta: float, clock: int, min_len: int, grace: int) -> int:
    """One sample into ADWIN (river's ``ADWIN.update``).

    Returns 0 (no change), +1 (a change to a higher mean: the recent part of the window
    is above the old part) or -1 (to a lower mean).
    """
    if sc[AD_LAST] != 0.0 or sc[AD_ROWS] == 0.0:
        adwin_reset(sc, tot, var, cur)
    # insert
    j = cur[0]
    tot[0, j] = x
    var[0, j] = 0.0
    cur[0] = j + 1
    sc[AD_WIDTH] += 1.0
    w = sc[AD_WIDTH]
    if w > 1.0:
        dv = x - sc[AD_TOTAL] / (w - 1.0)
        sc[AD_VAR] += (w - 1.0) * dv * dv / w
    sc[AD_TOTAL] += x
    _compress(sc, tot, var, cur)
    # detect
    result = 0
    sc[AD_TICK] += 1.0
    if int(sc[AD_TICK]) % clock == 0 and sc[AD_WIDTH] > grace:
        reduce = True
        while reduce:
            reduce = False
            done = False
            n0 = 0.0
            n1 = sc[AD_WIDTH]
            u0 = 0.0
            u1 = sc[AD_TOTAL]
            for idx in range(int(sc[AD_ROWS]) - 1, -1, -1):
                if done:
                    break
                size = 2.0 ** idx
                last_k = cur[idx] - 1
                for k in range(cur[idx]):
                    n0 += size
                    n1 -= size
                    u0 += tot[idx, k]
                    u1 -= tot[idx, k]
                    if idx == 0 and k == last_k:
                        done = True
                        break
                    delta_mean = u0 / n0 - u1 / n1
                    if (n1 >= min_len and n0 >= min_len
                            and _evaluate_cut(sc, n0, n1, delta_mean, delta, min_len)):
                        reduce = True
                        result = 1 if delta_mean < 0.0 else -1
                        if sc[AD_WIDTH] > 0:
                            n0 -= _delete_oldest(sc, tot, var, cur)
                            done = True
                            break
    sc[AD_LAST] = 1.0 if result != 0 else 0.0
    return result


class PageHinkley:
    """Page-Hinkley test on one stream (for tests and users); river's parameters."""

    def __init__(self, min_instances: int = 30, delta: float = 0.005, threshold: float = 50.0,
                 alpha: float = 1 - 0.0001, mode: str = "both") -> None:
        if mode not in ("up", "down", "both"):
            raise ValueError(f"mode must be 'up', 'down' or 'both', got {mode!r}")
        if min_instances < 1 or threshold <= 0 or not 0 < alpha <= 1:
            raise ValueError("need min_instances >= 1, threshold > 0, 0 < alpha <= 1")
        self.min_instances, self.delta, self.threshold = min_instances, delta, threshold
        self.alpha, self.mode = alpha, mode
        self._st = np.zeros(N_PH)
        ph_reset(self._st)
        self._mode = {"up": PH_UP, "down": PH_DOWN, "both": PH_BOTH}[mode]
        self.drift_detected = False

    def update(self, x: float) -> bool:
        self.drift_detected = bool(ph_update(self._st, float(x), self.min_instances, self.delta,
                                             self.threshold, self.alpha, self._mode))
        return self.drift_detected


class Adwin:
    """ADWIN on one stream (for tests and users); river's parameters."""

    def __init__(self, delta: float = 0.002, clock: int = 32, min_window_length: int = 5,
                 grace_period: int = 10) -> None:
        if not 0 < delta < 1 or clock < 1 or min_window_length < 1 or grace_period < 0:
            raise ValueError("need 0 < delta < 1, clock >= 1, min_window_length >= 1, grace >= 0")
        self.delta, self.clock = delta, clock
        self.min_window_length, self.grace_period = min_window_length, grace_period
        self._sc = np.zeros(N_AD)
        self._tot = np.zeros((ADWIN_ROWS, MAX_BUCKETS + 1))
        self._var = np.zeros((ADWIN_ROWS, MAX_BUCKETS + 1))
        self._cur = np.zeros(ADWIN_ROWS, dtype=np.int64)
        adwin_reset(self._sc, self._tot, self._var, self._cur)
        self.direction = 0
        self.drift_detected = False

    def update(self, x: float) -> bool:
        self.direction = int(adwin_update(self._sc, self._tot, self._var, self._cur, float(x),
                                          self.delta, self.clock, self.min_window_length,
                                          self.grace_period))
        self.drift_detected = self.direction != 0
        return self.drift_detected

    @property
    def width(self) -> int:
        return int(self._sc[AD_WIDTH])

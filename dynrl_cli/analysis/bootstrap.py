"""Percentile-bootstrap intervals over runs: pure numpy, vectorised (one matrix product
per block of resamples), the number of resamples a parameter."""

from __future__ import annotations

import contextlib
import functools
import hashlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

FloatArray = np.ndarray
Seed = int | np.random.Generator

#: Bands already computed (see :func:`remembering`); None: nothing is kept.
_BANDS: dict[tuple[object, ...], tuple[FloatArray, FloatArray, FloatArray]] | None = None


@contextlib.contextmanager
def remembering() -> Iterator[None]:
    """Within it, :func:`curve_band` keeps each band it computes (keyed on the curves'
    contents and the parameters), so a band computed ahead of time, e.g. while
    ``dynrl plot`` waits for its child process, is not computed again. The same inputs
    give the same band either way; :func:`forget` drops what is kept."""
    global _BANDS
    outer, _BANDS = _BANDS, {}
    try:
        yield
    finally:
        _BANDS = outer


def forget() -> None:
    """Drop the bands kept by :func:`remembering` (between the parts of a plot)."""
    if _BANDS is not None:
        _BANDS.clear()


@dataclass(frozen=True)
class Interval:
    """A point estimate and a percentile-bootstrap interval."""

    estimate: float
    lo: float
    hi: float


def resample_weights(n: int, n_resamples: int, seed: Seed = 0) -> FloatArray:
    """Bootstrap weights: each row holds how often each of ``n`` items was drawn, / n.

    Returns:
        shape (n_resamples, n); rows sum to 1 (a new array: the caller may change it).
    """
    if isinstance(seed, int | np.integer):
        return _weights(int(n), int(n_resamples), int(seed)).copy()
    counts = seed.multinomial(n, np.full(n, 1.0 / n), size=n_resamples)
    return np.asarray(counts / n, dtype=np.float64)


@functools.lru_cache(maxsize=64)
def _weights(n: int, n_resamples: int, seed: int) -> FloatArray:
    """The weights of an integer seed, drawn once: every interval of a plot resamples the
    same runs the same way (the same draws as a fresh generator each time)."""
    counts = np.random.default_rng(seed).multinomial(n, np.full(n, 1.0 / n), size=n_resamples)
    w = np.asarray(counts / n, dtype=np.float64)
    w.flags.writeable = False
    return w


def percentile_interval(replicates: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Order-statistic percentile interval of bootstrap replicates, shape (B,).

    lo is the floor((1-level)/2 * (B-1))-th, hi the ceil((1+level)/2 * (B-1))-th smallest
    replicate (no interpolation, so ``inf`` replicates are handled). NaNs are dropped.
    """
    r = np.sort(np.asarray(replicates, dtype=np.float64).ravel())
    r = r[~np.isnan(r)]
    if not r.size:
        return float("nan"), float("nan")
    b = r.size - 1
    return float(r[int(np.floor((1 - level) / 2 * b))]), float(r[int(np.ceil((1 + level) / 2 * b))])


def bootstrap_mean(values: np.ndarray, n_resamples: int = 2000, level: float = 0.95,
                   seed: Seed = 0) -> Interval:
    """Mean of per-run values with a percentile-bootstrap interval over runs.

    NaNs (e.g. runs without a detection) are left out before resampling.

    Args:
        values: shape (R,).
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    if not v.size:
        return Interval(float("nan"), float("nan"), float("nan"))
    est = float(v.mean())
    if v.size == 1 or np.all(v == v[0]):
        return Interval(est, est, est)
    reps = resample_weights(v.size, n_resamples, seed) @ v
    lo, hi = percentile_interval(reps, level)
    return Interval(est, lo, hi)


def bootstrap_curves(curves: np.ndarray, n_resamples: int = 1000, seed: Seed = 0) -> FloatArray:
    """Mean curves of bootstrap resamples of the runs.

    Args:
        curves: shape (R, T), one curve per run.

    Returns:
        shape (n_resamples, T).
    """
    c = np.asarray(curves, dtype=np.float64)
    return np.asarray(resample_weights(c.shape[0], n_resamples, seed) @ c)


def curve_band(curves: np.ndarray, window: int, n_resamples: int = 1000, level: float = 0.95,
               seed: Seed = 0, block: int = 1024) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Smoothed mean curve over runs and its pointwise percentile-bootstrap band.

    Each resample draws R runs with replacement, averages them and smooths the mean;
    lo/hi are the pointwise percentiles (as in :func:`percentile_interval`). Smoothing
    is linear, so the runs are smoothed once and each replicate is a weighted mean of
    the smoothed runs; the replicates are formed ``block`` episodes at a time (memory
    n_resamples x block).

    Args:
        curves: shape (R, T).

    Returns:
        (mean, lo, hi), each shape (T,).
    """
    c = np.ascontiguousarray(curves, dtype=np.float64)
    key = None
    if _BANDS is not None and isinstance(seed, int | np.integer):
        key = (hashlib.blake2b(c.data, digest_size=16).digest(), c.shape, int(window),
               int(n_resamples), float(level), int(seed), int(block))
        if key in _BANDS:
            return tuple(a.copy() for a in _BANDS[key])  # type: ignore[return-value]
    band = _curve_band(c, window, n_resamples, level, seed, block)
    if key is not None and _BANDS is not None:
        _BANDS[key] = tuple(a.copy() for a in band)  # type: ignore[assignment]
    return band


def _curve_band(curves: FloatArray, window: int, n_resamples: int, level: float, seed: Seed,
                block: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    from dynrl_cli.analysis.smoothing import smooth

    sm = smooth(curves, window)
    mean = sm.mean(axis=0)
    if sm.shape[0] < 2:
        return mean, mean.copy(), mean.copy()
    w = resample_weights(sm.shape[0], n_resamples, seed)
    b = n_resamples - 1
    k_lo, k_hi = int(np.floor((1 - level) / 2 * b)), int(np.ceil((1 + level) / 2 * b))
    lo, hi = np.empty_like(mean), np.empty_like(mean)
    wt = np.ascontiguousarray(w.T)
    for j in range(0, sm.shape[1], block):
        # (episodes, resamples): the order statistics along the contiguous axis
        reps = np.ascontiguousarray(sm[:, j:j + block].T) @ wt
        lo[j:j + block], hi[j:j + block] = _two_order_statistics(reps, k_lo, k_hi)
    return mean, lo, hi


def _two_order_statistics(a: FloatArray, k_lo: int, k_hi: int) -> tuple[FloatArray, FloatArray]:
    """The ``k_lo``-th and ``k_hi``-th smallest (from 0) of each row of ``a``, which is
    reordered in place; ``k_lo <= k_hi``. Two partitions with one index each: NumPy
    selects one index with SIMD code, but falls back to a scalar loop for several (about
    4x slower here), and after the first everything right of ``k_lo`` is at least its
    value, so the second searches only there. The values are exact, as one partition's."""
    a.partition(k_lo, axis=1)
    lo = a[:, k_lo].copy()
    if k_hi == k_lo:
        return lo, lo.copy()
    right = a[:, k_lo + 1:]
    right.partition(k_hi - k_lo - 1, axis=1)
    return lo, right[:, k_hi - k_lo - 1].copy()


def bootstrap_curve_stat(curves: np.ndarray, stat: Callable[[np.ndarray], np.ndarray],
                         n_resamples: int = 2000, level: float = 0.95, seed: Seed = 0,
                         block: int = 250) -> Interval:
    """A statistic of the mean curve over runs, with a bootstrap interval over runs.

    The estimate is ``stat(mean curve)``; each replicate is ``stat`` of the mean curve of
    R runs drawn with replacement (resamples evaluated ``block`` at a time to bound
    memory).

    Args:
        curves: shape (R, T).
        stat: maps shape (..., T) to shape (...), e.g. ``lambda c: peak_after(smooth(c, 25), s)``.
    """
    c = np.asarray(curves, dtype=np.float64)
    est = float(np.asarray(stat(c.mean(axis=0)[None, :]))[0])
    if c.shape[0] < 2:
        return Interval(est, est, est)
    w = resample_weights(c.shape[0], n_resamples, seed)
    reps = np.concatenate([np.asarray(stat(w[i:i + block] @ c), dtype=np.float64)
                           for i in range(0, n_resamples, block)])
    lo, hi = percentile_interval(reps, level)
    return Interval(est, lo, hi)

"""Paired comparisons of methods: differences by seed, t intervals, paired bootstrap,
Holm's correction. Pure numpy/scipy, no I/O.

The design shares seeds between methods and change starts (a run's seed fixes its
random streams), so two groups are compared on the seeds they have in common: the
difference of each seed's value, then a test on those differences. Definitions:
``docs/metrics.md`` (section "Paired comparisons").
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dynrl_cli.analysis.bootstrap import Seed, percentile_interval, resample_weights


@dataclass(frozen=True)
class Paired:
    """A mean paired difference (b - a over common seeds) with its interval and test."""

    diff: float
    lo: float
    hi: float
    p: float
    """Two-sided p-value of "no difference" (t-test on the differences, or the paired
    bootstrap's share of replicates on the other side of 0, doubled)."""
    pairs: int
    method: str
    """``t`` (Student t interval of the mean difference) or ``bootstrap`` (paired
    percentile bootstrap)."""


NAN_PAIRED = Paired(math.nan, math.nan, math.nan, math.nan, 0, "")


def paired_t(diffs: np.ndarray, level: float = 0.95) -> Paired:
    """Mean of per-seed differences with a t interval and a two-sided paired t-test
    (:func:`scipy.stats.ttest_rel` of the values, i.e. the one-sample t-test of their
    differences, and its ``confidence_interval``).

    NaNs are left out. With one difference the interval is empty (NaN) and p is NaN;
    with identical differences the interval is the point and p is 0 (or 1 if all zero).
    """
    from scipy.stats import ttest_rel

    d = np.asarray(diffs, dtype=np.float64).ravel()
    d = d[np.isfinite(d)]
    n = d.size
    if n == 0:
        return NAN_PAIRED
    m = float(d.mean())
    if n == 1:
        return Paired(m, math.nan, math.nan, math.nan, 1, "t")
    if float(d.std(ddof=1)) == 0.0:
        return Paired(m, m, m, 1.0 if m == 0 else 0.0, n, "t")
    with warnings.catch_warnings():  # near-identical differences: the numbers say it, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        res = ttest_rel(d, np.zeros(n))
        ci = res.confidence_interval(level)
    return Paired(m, float(ci.low), float(ci.high), float(res.pvalue), n, "t")


def welch_t(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> Paired:
    """mean(b) - mean(a) with a Welch t interval and test (for samples without common
    seeds): :func:`scipy.stats.ttest_ind` with ``equal_var=False`` and its
    ``confidence_interval``."""
    from scipy.stats import ttest_ind

    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size < 2 or y.size < 2:
        return NAN_PAIRED
    m = float(y.mean() - x.mean())
    if x.var(ddof=1) / x.size + y.var(ddof=1) / y.size == 0.0:
        return Paired(m, m, m, 1.0 if m == 0 else 0.0, min(x.size, y.size), "welch")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = ttest_ind(y, x, equal_var=False)
        ci = res.confidence_interval(level)
    return Paired(m, float(ci.low), float(ci.high), float(res.pvalue), min(x.size, y.size), "welch")


def common_seeds(seeds_a: Sequence[int] | np.ndarray, seeds_b: Sequence[int] | np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (ia, ib) of the seeds both groups have, in ascending seed order."""
    sa, sb = np.asarray(seeds_a), np.asarray(seeds_b)
    common = np.intersect1d(sa, sb)
    ia = np.array([int(np.flatnonzero(sa == s)[0]) for s in common], dtype=np.intp)
    ib = np.array([int(np.flatnonzero(sb == s)[0]) for s in common], dtype=np.intp)
    return ia, ib


def paired_bootstrap(curves_a: np.ndarray, curves_b: np.ndarray,
                     stat: Callable[[np.ndarray], np.ndarray], n_resamples: int = 2000,
                     level: float = 0.95, seed: Seed = 0, block: int = 250) -> Paired:
    """stat(mean curve of b) - stat(mean curve of a), runs paired by row (seed).

    Each replicate draws the same R seeds with replacement for both sides, so the
    interval reflects the paired design. ``inf`` values (e.g. "never recovered") are
    compared as such: inf - inf is dropped, x - inf is -inf. p is twice the smaller share
    of replicates at or beyond 0 on either side (at most 1).

    Args:
        curves_a, curves_b: shape (R, T), row i of both from the same seed.
        stat: maps (..., T) to (...), as in :func:`metrics.bootstrap_curve_stat`.
    """
    a = np.asarray(curves_a, dtype=np.float64)
    b = np.asarray(curves_b, dtype=np.float64)
    if a.shape[0] == 0 or a.shape != b.shape:
        return NAN_PAIRED
    with np.errstate(invalid="ignore"):
        est = float(np.asarray(stat(b.mean(0)[None]))[0] - np.asarray(stat(a.mean(0)[None]))[0])
    r = a.shape[0]
    if r < 2:
        return Paired(est, math.nan, math.nan, math.nan, r, "bootstrap")
    w = resample_weights(r, n_resamples, seed)
    reps = []
    for i in range(0, n_resamples, block):
        wi = w[i:i + block]
        with np.errstate(invalid="ignore"):
            reps.append(np.asarray(stat(wi @ b), dtype=np.float64) - np.asarray(stat(wi @ a), dtype=np.float64))
    rep = np.concatenate(reps)
    rep = rep[~np.isnan(rep)]
    if rep.size == 0:
        return Paired(est, math.nan, math.nan, math.nan, r, "bootstrap")
    lo, hi = percentile_interval(rep, level)
    p = min(1.0, 2 * min(float(np.mean(rep <= 0)), float(np.mean(rep >= 0))))
    return Paired(est, lo, hi, p, r, "bootstrap")


def holm(pvalues: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm's step-down adjusted p-values (family-wise error), NaN kept as NaN.

    The k-th smallest of m p-values is multiplied by (m - k + 1), made non-decreasing
    in that order, and capped at 1.
    """
    p = np.asarray(pvalues, dtype=np.float64)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    if m == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    adj = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    out[order] = adj
    return out


def verdict(x: Paired, alpha: float = 0.05, p: float | None = None) -> int:
    """+1 when the difference is significantly above 0 (p < alpha), -1 below, 0 unclear.

    ``p`` replaces ``x.p`` (e.g. a Holm-adjusted value).
    """
    pv = x.p if p is None else p
    if not math.isfinite(pv) or not math.isfinite(x.diff) and not math.isinf(x.diff):
        return 0
    if pv < alpha:
        return 1 if x.diff > 0 else -1 if x.diff < 0 else 0
    return 0

"""Metrics of adaptation to a change: pure numpy functions, no I/O, no plotting.

Curves are per-episode arrays whose *last* axis is the episode (shape ``(..., T)``); the
leading axes (runs, bootstrap resamples) are kept, so one call evaluates a metric for a
whole batch of curves. Episodes are numbered from 0. Every metric is defined once, with
its formula and defaults, in ``docs/metrics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

FloatArray = np.ndarray
Seed = int | np.random.Generator


# --- smoothing -------------------------------------------------------------------------

def smooth(x: np.ndarray, window: int) -> FloatArray:
    """Centred moving average along the last axis, same length as ``x``.

    Episode e averages episodes [e - (window-1)//2, e + window//2]; near the ends the
    window is cut to the episodes that exist (so the ends are means of fewer values).

    Args:
        x: shape (..., T).
        window: episodes per average; ``window <= 1`` returns a float copy.

    Returns:
        shape (..., T), float64.
    """
    a = np.asarray(x, dtype=np.float64)
    if window <= 1 or a.shape[-1] == 0:
        return a.copy()
    t = a.shape[-1]
    c = np.concatenate([np.zeros(a.shape[:-1] + (1,)), np.cumsum(a, axis=-1)], axis=-1)
    left, right = (window - 1) // 2, window // 2
    out = np.empty_like(a)
    if t >= window:  # full windows by slicing (fast); only the ends need index arrays
        out[..., left:t - right] = (c[..., window:] - c[..., :-window]) / window
        ends = np.r_[0:left, t - right:t]
    else:
        ends = np.arange(t)
    lo = np.clip(ends - left, 0, t)
    hi = np.clip(ends + right + 1, 0, t)
    out[..., ends] = (c[..., hi] - c[..., lo]) / (hi - lo)
    return out


def derivative(x: np.ndarray) -> FloatArray:
    """Per-episode difference d[e] = x[e] - x[e-1], with d[0] = 0. Shape (..., T)."""
    a = np.asarray(x, dtype=np.float64)
    return np.diff(a, axis=-1, prepend=a[..., :1])


# --- levels, peak, recovery, area ------------------------------------------------------

def window_mean(x: np.ndarray, lo: int, hi: int) -> FloatArray:
    """Mean over episodes [lo, hi) (clipped to the curve); NaN where that is empty.

    Args:
        x: shape (..., T). Returns shape (...).
    """
    a = np.asarray(x, dtype=np.float64)
    t = a.shape[-1]
    lo, hi = max(0, lo), min(t, hi)
    if hi <= lo:
        return np.full(a.shape[:-1], np.nan)
    return np.asarray(a[..., lo:hi].mean(axis=-1))


def pre_change_level(steps: np.ndarray, start: int, window: int = 100) -> FloatArray:
    """Mean of episodes [start - window, start): the level just before the change.

    Args:
        steps: shape (..., T). Returns shape (...).
    """
    return window_mean(steps, start - window, start)


def final_level(curve: np.ndarray, tail: int = 100) -> FloatArray:
    """Mean of the last ``tail`` episodes: the level the curve settles at.

    Args:
        curve: shape (..., T). Returns shape (...).
    """
    t = np.shape(curve)[-1]
    return window_mean(curve, t - tail, t)


def peak_after(curve: np.ndarray, start: int) -> FloatArray:
    """Maximum of ``curve`` over episodes [start, T); NaN when start >= T.

    Args:
        curve: shape (..., T), usually the smoothed steps. Returns shape (...).
    """
    a = np.asarray(curve, dtype=np.float64)
    if start >= a.shape[-1]:
        return np.full(a.shape[:-1], np.nan)
    return np.asarray(a[..., max(0, start):].max(axis=-1))


def peak_episode(curve: np.ndarray, start: int) -> FloatArray:
    """Episode of :func:`peak_after` (the first one if tied). Shape (...), float (NaN if none)."""
    a = np.asarray(curve, dtype=np.float64)
    if start >= a.shape[-1]:
        return np.full(a.shape[:-1], np.nan)
    s = max(0, start)
    return np.asarray(a[..., s:].argmax(axis=-1) + s, dtype=np.float64)


def recovery_reference(pre: np.ndarray | float, final: np.ndarray | float,
                       scale: float = 1.0) -> FloatArray:
    """The level a recovery is measured against: min(final, scale * pre).

    ``scale`` converts the pre-change level to the new room (the ratio of the shortest
    path lengths after / before the change); 1 compares with the old level itself.
    """
    return np.minimum(np.asarray(final, dtype=np.float64), scale * np.asarray(pre, dtype=np.float64))


def recovery_episodes(curve: np.ndarray, change_end: int, reference: np.ndarray | float,
                      tol: float = 0.10) -> FloatArray:
    """Episodes from ``change_end`` until ``curve`` stays at or below (1 + tol) * reference.

    The recovery episode is the first e >= change_end with curve[e'] <= (1 + tol) * ref
    for every e' >= e; the result is e - change_end (0 when the curve is already there).
    ``inf`` when the last episode is still above (not recovered within the run), NaN when
    change_end >= T or the reference is NaN.

    Args:
        curve: shape (..., T), usually the smoothed steps.
        reference: shape (...) or a scalar.

    Returns:
        shape (...), float.
    """
    a = np.asarray(curve, dtype=np.float64)
    t = a.shape[-1]
    ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), a.shape[:-1])
    if change_end >= t:
        return np.full(a.shape[:-1], np.nan)
    ce = max(0, change_end)
    above = a[..., ce:] > (1.0 + tol) * ref[..., None]
    n = above.shape[-1]
    # index of the last episode above the threshold, -1 if none
    last = np.where(above.any(axis=-1), n - 1 - np.argmax(above[..., ::-1], axis=-1), -1)
    out = np.where(last == n - 1, np.inf, (last + 1).astype(np.float64))
    return np.asarray(np.where(np.isnan(ref), np.nan, out))


def excess_area(curve: np.ndarray, start: int, level: np.ndarray | float) -> FloatArray:
    """Area between the curve and ``level`` from ``start`` on: sum of max(0, curve - level).

    In steps x episodes: the extra steps the change cost beyond its settled level.

    Args:
        curve: shape (..., T), usually the smoothed steps.
        level: shape (...) or a scalar, usually :func:`final_level` of the same curve.

    Returns:
        shape (...); NaN when start >= T.
    """
    a = np.asarray(curve, dtype=np.float64)
    if start >= a.shape[-1]:
        return np.full(a.shape[:-1], np.nan)
    lev = np.asarray(level, dtype=np.float64)[..., None]
    return np.asarray(np.clip(a[..., max(0, start):] - lev, 0.0, None).sum(axis=-1))


def excess_over(curve: np.ndarray, start: int, optimum: np.ndarray | float) -> FloatArray:
    """Steps above the optimum from ``start`` on: sum over e >= start of max(0, curve_e - optimum_e).

    The optimum is the same for every method (the shortest path in effect, from the
    geometry), so this area does not reward a method for settling at a worse level.

    Args:
        curve: shape (..., T), per-run steps (or a mean curve).
        optimum: shape (T,) or a scalar, the fewest steps of each episode.

    Returns:
        shape (...); NaN when start >= T.
    """
    a = np.asarray(curve, dtype=np.float64)
    t = a.shape[-1]
    if start >= t:
        return np.full(a.shape[:-1], np.nan)
    o = np.broadcast_to(np.asarray(optimum, dtype=np.float64), (t,))
    s = max(0, start)
    return np.asarray(np.clip(a[..., s:] - o[s:], 0.0, None).sum(axis=-1))


def excess_vs(curve: np.ndarray, control: np.ndarray, start: int) -> FloatArray:
    """Sum over e >= start of curve_e - control_e (signed): the extra steps a run spent
    after the change compared with its twin without the change (same seed).

    Args:
        curve, control: shape (..., T), row by row the same seed.

    Returns:
        shape (...); NaN when start >= T.
    """
    a = np.asarray(curve, dtype=np.float64)
    c = np.asarray(control, dtype=np.float64)
    if start >= a.shape[-1]:
        return np.full(a.shape[:-1], np.nan)
    s = max(0, start)
    return np.asarray((a[..., s:] - c[..., s:]).sum(axis=-1))


def policy_entropy(q: np.ndarray, tau: float) -> FloatArray:
    """Normalised entropy in [0, 1] of the Boltzmann policy exp(q / tau) over the last axis.

    Args:
        q: shape (..., A), Q-values. Returns shape (...).
    """
    a = np.asarray(q, dtype=np.float64)
    z = (a - a.max(axis=-1, keepdims=True)) / tau
    w = np.exp(z)
    tot = w.sum(axis=-1, keepdims=True)
    pr = w / tot
    logp = z - np.log(tot)
    h = -(pr * logp).sum(axis=-1)
    return np.asarray(h / math.log(a.shape[-1]))


# --- detections ------------------------------------------------------------------------

def false_detections(detections: np.ndarray, start: int) -> FloatArray:
    """Detections in episodes [0, start), before anything changed.

    Args:
        detections: per-episode counts, shape (..., T). Returns shape (...).
    """
    a = np.asarray(detections, dtype=np.float64)
    return np.asarray(a[..., : max(0, start)].sum(axis=-1))


def truncated_episodes(truncated: np.ndarray) -> FloatArray:
    """Episodes cut by the step cap. ``truncated``: bool, shape (..., T) -> shape (...)."""
    return np.asarray(np.asarray(truncated, dtype=bool).sum(axis=-1), dtype=np.float64)


def states_near_segment(segment: np.ndarray, nx: int, ny: int, cell_w: float, cell_h: float,
                        n_cells: float = 2.0) -> np.ndarray:
    """States whose cell centre lies within ``n_cells`` cells of a segment.

    State index = j * nx + i (i the column from the left, j the row from the bottom);
    the cell size used for the distance is max(cell_w, cell_h).

    Args:
        segment: (4,) x1, y1, x2, y2 in mm, e.g. the part of the room the changing wall
            sweeps (its initial to its final free end).

    Returns:
        bool, shape (nx * ny,).
    """
    x1, y1, x2, y2 = (float(v) for v in segment)
    j, i = np.divmod(np.arange(nx * ny), nx)
    px, py = (i + 0.5) * cell_w, (j + 0.5) * cell_h
    dx, dy = x2 - x1, y2 - y1
    ll = dx * dx + dy * dy
    u = np.zeros_like(px) if ll == 0.0 else np.clip(((px - x1) * dx + (py - y1) * dy) / ll, 0.0, 1.0)
    d = np.hypot(px - (x1 + u * dx), py - (y1 + u * dy))
    return np.asarray(d <= n_cells * max(cell_w, cell_h))


def greedy_changed(q_before: np.ndarray, q_after: np.ndarray) -> np.ndarray:
    """States whose greedy action differs between two Q-tables, among learned states.

    A state counts only if its Q-values are not all equal in at least one table (a state
    never updated has no greedy action). Ties resolve to the lowest action index.

    Args:
        q_before, q_after: shape (S, A). Returns bool, shape (S,).
    """
    qb, qa = np.asarray(q_before), np.asarray(q_after)
    learned = (np.ptp(qb, axis=-1) > 0) | (np.ptp(qa, axis=-1) > 0)
    return np.asarray(learned & (qb.argmax(axis=-1) != qa.argmax(axis=-1)))


def detection_delay(snap_episodes: np.ndarray, snap_detections: np.ndarray, affected: np.ndarray,
                    episode_detections: np.ndarray, start: int) -> float:
    """Episodes from the change start to the first detection in an affected state, from
    snapshots: the fallback for runs without a detection log (else :func:`score_detections`).

    Per-state counts are only known at snapshots, so the first affected detection is
    located to a snapshot interval (p, q]: q is the first snapshot episode >= start whose
    cumulative affected count exceeds the count at the last snapshot before ``start``
    (0 if there is none), p the snapshot before q (or start - 1). The delay is
    e1 - start, with e1 the first episode in (max(p, start - 1), q] with any detection
    (exact when snapshots are taken every episode). NaN when no affected state has a
    detection by the last snapshot.

    Args:
        snap_episodes: (K,) episodes after which the snapshots were taken, ascending.
        snap_detections: (K, S) cumulative per-state detection counts.
        affected: (S,) bool.
        episode_detections: (T,) detections per episode of the same run.
        start: the change start t_ES.
    """
    eps = np.asarray(snap_episodes, dtype=np.int64)
    aff = np.asarray(snap_detections)[:, np.asarray(affected, dtype=bool)].sum(axis=1)
    before = np.nonzero(eps < start)[0]
    base = float(aff[before[-1]]) if before.size else 0.0
    after = np.nonzero((eps >= start) & (aff > base))[0]
    if not after.size:
        return float("nan")
    k = int(after[0])
    p = max(int(eps[k - 1]) if k > 0 else start - 1, start - 1)
    q = int(eps[k])
    det = np.asarray(episode_detections)
    hits = np.nonzero(det[p + 1: q + 1] > 0)[0]
    e1 = p + 1 + int(hits[0]) if hits.size else q
    return float(e1 - start)


# --- detection scores against the ground truth ------------------------------------------

#: Episodes after the change that still belong to its window (docs/metrics.md).
WINDOW_POST = 200


def change_window(kind: str, start: int, duration: int, hold: int = 500,
                  post: int = WINDOW_POST) -> tuple[int, int]:
    """Episodes [lo, hi) in which a detection is one of the change.

    - ``extend``: [t_ES, t_EE + post), t_EE = t_ES + duration;
    - ``abrupt``, ``goal`` (the change takes one episode): [t_ES, t_ES + post);
    - ``retract`` (extends, holds ``hold`` episodes, returns over ``duration``):
      [t_ES, t_ES + 2 duration + hold + post), the whole excursion;
    - ``none``: the empty window (t_ES, t_ES).

    Raises:
        ValueError: for an unknown kind.
    """
    lo = int(start)
    if kind == "extend":
        return lo, lo + int(duration) + post
    if kind in ("abrupt", "goal"):
        return lo, lo + post
    if kind == "retract":
        return lo, lo + 2 * int(duration) + int(hold) + post
    if kind == "none":
        return lo, lo
    raise ValueError(f"unknown change kind {kind!r}")


@dataclass(frozen=True)
class DetectionScore:
    """The detection scores of one run against the affected states (docs/metrics.md)."""

    precision: float
    """Share of the states detected in the window that are affected; NaN without a detection."""
    recall: float
    """Share of the affected states detected at least once in the window; NaN without any."""
    f1: float
    """2 |detected & affected| / (|detected| + |affected|); 0 without a detection."""
    delay: float
    """First detection in an affected state within the window, episodes after t_ES; NaN if none."""
    detected_states: int
    """States with a detection in the window."""
    hits: int
    """Affected states with a detection in the window."""


def score_detections(events: np.ndarray, affected: np.ndarray, window: tuple[int, int],
                     complete_until: int | None = None) -> DetectionScore:
    """Precision, recall, F1 and delay of one run's detections in a change window.

    Args:
        events: (n, 2) every detection of the run as (episode, state), any order.
        affected: (S,) bool, the states the change affects (the truth).
        window: episodes [lo, hi) of the change, from :func:`change_window`; lo is t_ES.
        complete_until: when the run's log overflowed, the episode from which on it may
            miss detections (the episode of its last entry); the set scores are then NaN
            if the window reaches it, and the delay is NaN if no affected detection came
            before it.

    Raises:
        ValueError: events of the wrong shape or with a state outside ``affected``.
    """
    ev = np.asarray(events, dtype=np.int64)
    if ev.size == 0:
        ev = ev.reshape(0, 2)
    if ev.ndim != 2 or ev.shape[1] != 2:
        raise ValueError(f"events must have shape (n, 2), got {ev.shape}")
    aff = np.asarray(affected, dtype=bool)
    n_states = aff.size
    ep, st = ev[:, 0], ev[:, 1]
    if ev.shape[0] and (st.min() < 0 or st.max() >= n_states):
        raise ValueError(f"event states must lie in 0..{n_states - 1}")
    lo, hi = int(window[0]), int(window[1])
    inw = (ep >= lo) & (ep < hi)
    det = np.zeros(n_states, dtype=bool)
    det[st[inw]] = True
    nd, na = int(det.sum()), int(aff.sum())
    tp = int((det & aff).sum())
    hit = inw & aff[st]
    if complete_until is not None:
        hit &= ep < complete_until
    delay = float(ep[hit].min() - lo) if hit.any() else math.nan
    if complete_until is not None and complete_until < hi:
        return DetectionScore(math.nan, math.nan, math.nan, delay, nd, tp)
    precision = tp / nd if nd else math.nan
    recall = tp / na if na else math.nan
    f1 = 2.0 * tp / (nd + na) if na else math.nan
    return DetectionScore(precision, recall, f1, delay, nd, tp)


def false_alarm_rate(detections: np.ndarray, start: int, per: float = 1000.0) -> FloatArray:
    """Detections per ``per`` episodes in episodes [0, start), before anything changed.

    ``start`` is clipped to the curve's length; NaN when no episode precedes it.

    Args:
        detections: per-episode counts, shape (..., T). Returns shape (...).
    """
    a = np.asarray(detections, dtype=np.float64)
    n = min(max(0, int(start)), a.shape[-1])
    if n == 0:
        return np.full(a.shape[:-1], np.nan)
    return np.asarray(a[..., :n].sum(axis=-1) * (per / n))


def rank(values: Sequence[float] | np.ndarray, higher_is_better: bool = False) -> FloatArray:
    """Competition ranks (1 = best; ties share the best rank of the tie: 1, 1, 3).

    ``inf`` ranks as the worst value (``-inf`` when higher is better); NaN gets no rank
    (NaN in the result).
    """
    v = np.asarray(values, dtype=np.float64)
    key = -v if higher_is_better else v
    out = np.full(v.shape, np.nan)
    ok = ~np.isnan(key)
    k = key[ok]
    out[ok] = [1.0 + float(np.sum(k < x)) for x in k]
    return out


# --- bootstrap -------------------------------------------------------------------------

@dataclass(frozen=True)
class Interval:
    """A point estimate and a percentile-bootstrap interval."""

    estimate: float
    lo: float
    hi: float


def _rng(seed: Seed) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def resample_weights(n: int, n_resamples: int, seed: Seed = 0) -> FloatArray:
    """Bootstrap weights: each row holds how often each of ``n`` items was drawn, / n.

    Returns:
        shape (n_resamples, n); rows sum to 1.
    """
    counts = _rng(seed).multinomial(n, np.full(n, 1.0 / n), size=n_resamples)
    return np.asarray(counts / n, dtype=np.float64)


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
               seed: Seed = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Smoothed mean curve over runs and its pointwise percentile-bootstrap band.

    Each resample draws R runs with replacement, averages them and smooths the mean;
    lo/hi are the pointwise percentiles (as in :func:`percentile_interval`).

    Args:
        curves: shape (R, T).

    Returns:
        (mean, lo, hi), each shape (T,).
    """
    c = np.asarray(curves, dtype=np.float64)
    mean = smooth(c.mean(axis=0), window)
    if c.shape[0] < 2:
        return mean, mean.copy(), mean.copy()
    reps = np.sort(smooth(bootstrap_curves(c, n_resamples, seed), window), axis=0)
    b = n_resamples - 1
    lo = reps[int(np.floor((1 - level) / 2 * b))]
    hi = reps[int(np.ceil((1 + level) / 2 * b))]
    return mean, lo, hi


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

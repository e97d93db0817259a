"""Metrics of adaptation to a change: pure numpy functions, no I/O, no plotting.

Curves are per-episode arrays whose *last* axis is the episode (shape ``(..., T)``); the
leading axes (runs, bootstrap resamples) are kept, so one call evaluates a metric for a
whole batch of curves. Episodes are numbered from 0. Every metric is defined once, with
its formula and defaults, in ``docs/metrics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dynrl_cli.analysis.smoothing import smooth as smooth  # re-exported: part of the metrics' API

FloatArray = np.ndarray


# --- smoothing -------------------------------------------------------------------------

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


def visited_between(q_before: np.ndarray, q_after: np.ndarray) -> np.ndarray:
    """(S,) bool: the states whose Q-values changed between two snapshots, i.e. the states
    visited in between (every step from a state updates one of its Q-values; a reset
    only touches a detected, hence visited, state)."""
    return np.asarray((np.asarray(q_before) != np.asarray(q_after)).any(axis=-1))


def permutation_null(detected: np.ndarray, visited: np.ndarray, affected: np.ndarray) -> tuple[float, float]:
    """Precision and recall a detector would score by chance: the mean over permutations
    that put the run's |D| detected states at random among the states V visited in the
    same window (D is counted in V). Exact, not sampled: a random |D|-subset of V holds
    |D| |A & V| / |V| affected states on average (the hypergeometric mean), so the null
    precision is |A & V| / |V| and the null recall |D| |A & V| / (|V| |A|). NaN without
    a detection (precision) or without affected states (recall).

    Args:
        detected, visited, affected: (S,) bool.
    """
    d = np.asarray(detected, dtype=bool)
    v = np.asarray(visited, dtype=bool) | d
    a = np.asarray(affected, dtype=bool)
    nd, nv, na = int(d.sum()), int(v.sum()), int(a.sum())
    if nd == 0 or nv == 0:
        return math.nan, (0.0 if na and nd == 0 else math.nan)
    share = int((a & v).sum()) / nv
    return share, (nd * share / na if na else math.nan)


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
    """Competition ranks (1 = best; ties share the best rank of the tie: 1, 1, 3), by
    :func:`scipy.stats.rankdata` (``method="min"``).

    ``inf`` ranks as the worst value (``-inf`` when higher is better); NaN gets no rank
    (NaN in the result).
    """
    from scipy.stats import rankdata

    v = np.asarray(values, dtype=np.float64)
    key = -v if higher_is_better else v
    out = np.full(v.shape, np.nan)
    ok = ~np.isnan(key)
    if ok.any():
        out[ok] = rankdata(key[ok], method="min")
    return out


# --- bootstrap (defined in bootstrap.py, re-exported) ------------------------------------

from dynrl_cli.analysis.bootstrap import (  # noqa: E402
    Interval,
    bootstrap_curve_stat,
    bootstrap_curves,
    bootstrap_mean,
    curve_band,
    percentile_interval,
    resample_weights,
)

__all__ = ["Interval", "bootstrap_curve_stat", "bootstrap_curves", "bootstrap_mean", "curve_band",
           "percentile_interval", "resample_weights"]

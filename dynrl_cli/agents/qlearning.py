"""Tabular Q-learning with Boltzmann selection (the paper's section 2), as compiled kernels.

The functions act on one state's row of Q-values (shape (A,)) so the batch engine can
call them for any slot and state; they are also the reference implementation used by
the tests.

Equations:
    pi(a|s) = exp(Q(s,a)/tau) / sum_b exp(Q(s,b)/tau)                  (paper eq. 2)
    H(s)    = -(1/log|A|) sum_a pi(a|s) log pi(a|s)                     (paper eq. 4)
    Q(s,a) += alpha (r + gamma max_b Q(s',b) - Q(s,a)); target r if terminal (eq. 1)
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def boltzmann_probs(q: np.ndarray, tau: float) -> np.ndarray:
    """Boltzmann policy of one state, computed stably (the max is subtracted)."""
    m = q.max()
    e = np.exp((q - m) / tau)
    return e / e.sum()


@nb.njit(cache=True, inline="always")
def boltzmann_weights(Q: np.ndarray, b: int, s: int, tau: float, W: np.ndarray, wb: int,
                      ws: int) -> tuple[float, float]:
    """The unnormalised Boltzmann weights of ``Q[b, s]`` (Q of shape (B, S, A)):
    ``W[wb, ws, a] = exp((Q[b, s, a] - M) / tau)`` with M the largest Q-value (subtracted
    for stability). Returns (sum of the weights, M). The one place the policy's
    exponentials are computed: the draws, the entropy and the engine's policy cache all
    use these numbers, so they agree bit for bit."""
    n = Q.shape[2]
    m = Q[b, s, 0]
    for a in range(1, n):
        if Q[b, s, a] > m:
            m = Q[b, s, a]
    z = 0.0
    for a in range(n):
        e = math.exp((Q[b, s, a] - m) / tau)
        W[wb, ws, a] = e
        z += e
    return z, m


@nb.njit(cache=True, inline="always")
def draw_from_weights(W: np.ndarray, wb: int, ws: int, n: int, z: float, u: float) -> int:
    """Action drawn by inverse CDF from the weights ``W[wb, ws, :n]`` (sum ``z``) with the
    uniform ``u`` in [0, 1)."""
    thresh = u * z
    c = 0.0
    for a in range(n):
        c += W[wb, ws, a]
        if thresh < c:
            return a
    return n - 1


@nb.njit(cache=True, inline="always")
def entropy_from_weights(Q: np.ndarray, b: int, s: int, tau: float, W: np.ndarray, wb: int,
                         ws: int, z: float, m: float) -> float:
    """Normalised entropy in [0, 1] (eq. 4) of the policy of ``Q[b, s]`` from its weights
    (:func:`boltzmann_weights`): p_a = W_a / z, log p_a = (Q_a - M) / tau - log z."""
    n = Q.shape[2]
    logz = math.log(z)
    h = 0.0
    for a in range(n):
        x = (Q[b, s, a] - m) / tau
        p = W[wb, ws, a] / z
        if p > 0.0:
            h -= p * (x - logz)
    h /= math.log(n)
    return min(1.0, max(0.0, h))


@nb.njit(cache=True)
def sample_at(Q: np.ndarray, b: int, s: int, tau: float, u: float, scratch: np.ndarray) -> int:
    """Action drawn from the Boltzmann policy of ``Q[b, s]`` (Q of shape (B, S, A)) by
    inverse CDF with the uniform ``u`` in [0, 1); ``scratch`` (A,) holds the weights."""
    n = Q.shape[2]
    W = scratch.reshape(1, 1, n)
    z, _ = boltzmann_weights(Q, b, s, tau, W, 0, 0)
    return draw_from_weights(W, 0, 0, n, z, u)


@nb.njit(cache=True)
def boltzmann_sample_into(q: np.ndarray, tau: float, u: float, scratch: np.ndarray) -> int:
    """:func:`sample_at` for one state's row ``q`` (A,)."""
    return sample_at(q.reshape(1, 1, q.shape[0]), 0, 0, tau, u, scratch)


@nb.njit(cache=True)
def boltzmann_sample(q: np.ndarray, tau: float, u: float) -> int:
    """Action drawn from the Boltzmann policy with the uniform draw ``u`` in [0, 1)."""
    return boltzmann_sample_into(q, tau, u, np.empty(q.shape[0]))


@nb.njit(cache=True)
def entropy_at(Q: np.ndarray, b: int, s: int, tau: float) -> float:
    """Normalised entropy in [0, 1] of the Boltzmann policy of ``Q[b, s]`` (eq. 4)."""
    W = np.empty((1, 1, Q.shape[2]))
    z, m = boltzmann_weights(Q, b, s, tau, W, 0, 0)
    return entropy_from_weights(Q, b, s, tau, W, 0, 0, z, m)


@nb.njit(cache=True)
def policy_entropy(q: np.ndarray, tau: float) -> float:
    """Normalised entropy in [0, 1] of the Boltzmann policy of one state's row ``q`` (A,)."""
    return entropy_at(q.reshape(1, 1, q.shape[0]), 0, 0, tau)


@nb.njit(cache=True, inline="always")
def q_learned(q_sa: float, r: float, q_next_max: float, terminal: bool, alpha: float,
              gamma: float) -> float:
    """Q(s, a) after one Q-learning update (eq. 1); the target is r when terminal."""
    target = r if terminal else r + gamma * q_next_max
    return q_sa + alpha * (target - q_sa)


@nb.njit(cache=True)
def q_update(q_s: np.ndarray, a: int, r: float, q_next_max: float, terminal: bool,
             alpha: float, gamma: float) -> None:
    """In-place Q-learning update of ``q_s[a]`` (eq. 1); the target is r when terminal."""
    q_s[a] = q_learned(q_s[a], r, q_next_max, terminal, alpha, gamma)


@nb.njit(cache=True)
def reset_to_mean(q_s: np.ndarray) -> None:
    """The paper's reaction to a detection: every Q(s, .) becomes the mean of Q(s, .)."""
    m = q_s.mean()
    for a in range(q_s.shape[0]):
        q_s[a] = m

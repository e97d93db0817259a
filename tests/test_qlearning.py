"""Q-learning update, Boltzmann selection and the reset to the mean."""

from __future__ import annotations

import numpy as np
import pytest

from dynrl_cli.agents.qlearning import boltzmann_probs, boltzmann_sample, q_update, reset_to_mean


def test_q_update_bootstraps_and_terminal_uses_reward_only() -> None:
    q = np.array([5.0, 5.0])
    q_update(q, 0, 0.0, 4.0, False, 0.1, 0.9)
    assert q[0] == pytest.approx(5.0 + 0.1 * (0.9 * 4.0 - 5.0))
    q_update(q, 1, 10.0, 123.0, True, 0.1, 0.9)
    assert q[1] == pytest.approx(5.0 + 0.1 * (10.0 - 5.0))


def test_reset_to_mean() -> None:
    q = np.array([1.0, 2.0, 3.0, 6.0])
    reset_to_mean(q)
    assert q.tolist() == [3.0] * 4


def test_boltzmann_is_stable_for_large_values() -> None:
    p = boltzmann_probs(np.array([1000.0, 1000.0 - 0.1]), 0.1)
    assert np.isfinite(p).all()
    assert p[0] == pytest.approx(np.e / (1 + np.e))


def test_boltzmann_sample_follows_the_policy() -> None:
    q = np.array([0.3, 0.1, 0.0, 0.25])
    tau = 0.1
    p = boltzmann_probs(q, tau)
    rng = np.random.default_rng(0)
    n = 40_000
    counts = np.bincount([boltzmann_sample(q, tau, u) for u in rng.random(n)], minlength=4)
    # within 5 standard errors of the expected counts
    se = np.sqrt(n * p * (1 - p))
    assert np.all(np.abs(counts - n * p) < 5 * se + 1)
    # the inverse-CDF mapping is exact at the boundaries
    assert boltzmann_sample(q, tau, 0.0) == 0
    assert boltzmann_sample(q, tau, np.nextafter(1.0, 0.0)) == 3

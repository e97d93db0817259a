"""The entropy-MACD detector against hand-computed sequences with known detection points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynrl_cli.agents.detector import MacdDetector
from dynrl_cli.agents.qlearning import policy_entropy

# With ema_short=1 (k=1), ema_long=3 (k=0.5), signal=2, theta_t=1, the samples
# 1, 1, 0, 0 give (by hand):
#   update 1: EMA_s=1, EMA_l=1,    MACD=0      (no signal yet)
#   update 2: EMA_s=1, EMA_l=1,    MACD=0,     signal=0       MACD !< signal
#   update 3: EMA_s=0, EMA_l=0.5,  MACD=-0.5,  signal=-0.25   MACD < signal
#   update 4: EMA_s=0, EMA_l=0.25, MACD=-0.25, signal=-0.375  upward cross, MACD<0,
#             rise 0.25 > theta_m  -> detection at update 4.
HAND = [1.0, 1.0, 0.0, 0.0]
HAND_MACD = [0.0, 0.0, -0.5, -0.25]
HAND_SIGNAL = [0.0, 0.0, -0.25, -0.375]


def small(**kw: object) -> MacdDetector:
    args: dict = {"theta_t": 1, "ema_short": 1, "ema_long": 3, "signal": 2, "theta_m": 0.01}
    args.update(kw)
    return MacdDetector(n_states=2, **args)


def test_hand_sequence_macd_signal_and_detection_point() -> None:
    det = small()
    hits = []
    for i, h in enumerate(HAND):
        hits.append(det.update(0, h))
        assert det.macd(0) == pytest.approx(HAND_MACD[i])
        if i >= 1:
            assert det.signal_value(0) == pytest.approx(HAND_SIGNAL[i])
    assert hits == [False, False, False, True]
    assert det.drift_detected


def test_rise_below_theta_m_is_not_a_detection() -> None:
    det = small(theta_m=0.3)  # the rise at update 4 is 0.25
    assert [det.update(0, h) for h in HAND] == [False] * 4


def test_positive_macd_cross_is_not_a_detection() -> None:
    # 0, 0, 1, 1: MACD 0, 0, +0.5, +0.25 — rises are above zero or downward: never.
    det = small()
    assert [det.update(0, h) for h in [0.0, 0.0, 1.0, 1.0, 1.0]] == [False] * 5


def test_states_are_independent() -> None:
    det = small()
    out = []
    for h in HAND:
        out.append(det.update(0, h))
        det.update(1, 0.5)  # a flat stream in another state changes nothing in state 0
    assert out == [False, False, False, True]
    assert det.n_macd(1) == 4 and det.macd(1) == 0.0


def test_theta_t_feeds_every_theta_t_th_sample() -> None:
    det = small(theta_t=3)
    stream = []
    for h in HAND:
        stream += [0.77, 0.12, h]  # only every third sample reaches the EMAs
    hits = [det.update(0, h) for h in stream]
    assert np.flatnonzero(hits).tolist() == [11]
    assert det.n_macd(0) == 4


def test_feed_mean_uses_the_mean_of_theta_t_samples() -> None:
    det = small(theta_t=2, feed="mean")
    stream = []
    for h in HAND:
        stream += [h + 0.25, h - 0.25]  # means are the hand sequence
    hits = [det.update(0, h) for h in stream]
    assert np.flatnonzero(hits).tolist() == [7]
    assert det.macd(0) == pytest.approx(-0.25)


def test_ema_signal_option() -> None:
    # EMA signal with signal=2: k=2/3; s1=0, s2=0, s3=-1/3, s4=-1/3*1/3 + 2/3*-0.25 = -5/18
    det = small(signal_kind="ema")
    hits = [det.update(0, h) for h in HAND]
    assert det.signal_value(0) == pytest.approx(-5.0 / 18.0)
    # at update 4: MACD -0.25 > -5/18 and was below (-0.5 < -1/3): detection
    assert hits == [False, False, False, True]


def test_no_detection_before_signal_exists() -> None:
    # signal=4: the signal exists from the 4th MACD value on; the cross at update 4
    # has no signal at update 3, so nothing can be detected.
    det = small(signal=4)
    assert [det.update(0, h) for h in HAND] == [False] * 4


def test_reset_history_forgets_state() -> None:
    det = small(reset_history=True)
    for h in HAND:
        det.update(0, h)
    assert det.drift_detected and det.n_macd(0) == 0
    det2 = small()
    for h in HAND:
        det2.update(0, h)
    assert det2.n_macd(0) == 4


def test_paper_parameters_detect_reversal_of_a_downward_trend() -> None:
    # An accelerating fall of the entropy keeps MACD below its signal; a rise of 0.2
    # then lifts MACD by more than theta_m while it is still negative. With the paper's
    # parameters (theta_t=5, spans 12/26, signal 9, theta_m=0.01) the detection comes
    # at the first EMA update after the rise: its 5th sample (index 4).
    det = MacdDetector(n_states=1)
    fall = [0.9 - 0.85 * (i / 1000) ** 2 for i in range(1000)]
    assert not any(det.update(0, h) for h in fall)
    assert det.macd(0) < det.signal_value(0) < 0
    hits = [det.update(0, fall[-1] + 0.2) for _ in range(100)]
    assert np.flatnonzero(hits).tolist() == [4]


def test_small_rise_is_not_detected_with_paper_parameters() -> None:
    # A rise of 0.05 lifts MACD by (k_s - k_l) * 0.05 ~ 0.004 < theta_m = 0.01.
    det = MacdDetector(n_states=1)
    for i in range(1000):
        det.update(0, 0.9 - 0.85 * (i / 1000) ** 2)
    assert not any(det.update(0, 0.1) for _ in range(100))


def test_exponential_fall_keeps_macd_above_signal() -> None:
    # A decelerating (exponential) fall makes MACD rise towards 0, so it sits above its
    # lagging signal: a later jump is then no *upward cross* and is not detected.
    det = MacdDetector(n_states=1)
    for i in range(1000):
        det.update(0, 0.9 * np.exp(-i / 300))
    assert det.macd(0) > det.signal_value(0)
    assert not any(det.update(0, 0.2) for _ in range(100))


def test_detector_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="ema_short"):
        MacdDetector(ema_short=26, ema_long=12)
    with pytest.raises(ValueError, match="theta_t"):
        MacdDetector(theta_t=0)
    with pytest.raises(ValueError, match="signal_kind"):
        MacdDetector(signal_kind="wma")


def test_entropy_values() -> None:
    assert policy_entropy(np.full(8, 3.0), 0.1) == pytest.approx(1.0)
    q = np.array([10.0, 0, 0, 0, 0, 0, 0, 0])
    assert policy_entropy(q, 0.1) == pytest.approx(0.0, abs=1e-12)
    # two actions, probabilities (e/(1+e), 1/(1+e)) at tau=1, Q=(1, 0), log base 2
    p = math.e / (1 + math.e)
    expected = -(p * math.log(p) + (1 - p) * math.log(1 - p)) / math.log(2)
    assert policy_entropy(np.array([1.0, 0.0]), 1.0) == pytest.approx(expected)

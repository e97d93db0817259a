"""The centred moving average every curve of the analysis is smoothed with (its own
module, so that metrics and bootstrap both use it without importing each other)."""

from __future__ import annotations

import numpy as np

FloatArray = np.ndarray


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

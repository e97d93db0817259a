"""The paper's classification of dynamic environments (section 4), from entropy curves.

A task under a method is typed by the per-episode derivative of the policy entropy after
the change starts, dH_C(t_E):

- (a) influence present / (b) absent: (b) when the entropy never rises significantly;
- (1) impulse-like rises / (2) a continued small positive derivative;
- (i) prophase / (ii) metaphase / (iii) anaphase: the learning phase, read off the
  entropy curve of the same method without change, in which the first rise t_EC falls.

The paper's conditions (dH_C <= 0 for every episode, ...) are exact; on recorded curves
noise makes dH_C positive somewhere always, so a rise must clear thresholds scaled by
the curve's own noise. Definitions and defaults: ``docs/metrics.md``. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from dynrl_cli.analysis.metrics import derivative, smooth

PHASES = ("i", "ii", "iii")
#: The entropies a classification can be read from (docs/metrics.md, "Which entropy").
BASES = ("all", "affected", "visited")
TREND_FACTOR = 10


@dataclass(frozen=True)
class ClassifyParams:
    """Thresholds of the classification; every one is documented in docs/metrics.md."""

    smooth: int = 10
    """Moving-average window (episodes) on the mean entropy curve before differencing."""
    rise_k: float = 6.0
    """A rise is significant above max(rise_floor, rise_k * noise sd of the smoothed curve)."""
    rise_floor: float = 0.02
    """Smallest significant rise of the mean entropy (entropy is in [0, 1])."""
    slope_k: float = 3.0
    """An episode is part of a fast burst when dH > slope_k * noise sd of dH."""
    sustain_factor: float = 3.0
    """A burst of at least sustain_factor * smooth episodes is sustained, not an impulse."""
    impulse_share: float = 0.5
    """Type (1) when at least this share of the rise comes from short bursts."""
    post: int = 100
    """Episodes after the change end t_EE still examined for a rise."""
    phase_smooth: int = 50
    """Moving-average window on the reference (no-change) entropy curve."""
    phase_tail: int = 100
    """Episodes at the end of the reference curve that give its final level."""
    metaphase_at: float = 1 / 3
    """Share of the entropy drop (initial to final level) at which the metaphase starts."""
    anaphase_at: float = 2 / 3
    """Share of the entropy drop at which the anaphase starts."""
    entropy: str = "all"
    """Which entropy: over all reachable states, the affected states, or the visited ones."""
    snapshot_gap: int = 10
    """Largest gap (episodes) between snapshots for the entropy over a fixed set of states."""
    control_margin: float = 1.1
    """Calibration on the no-change runs: a rise must also exceed ``control_margin`` times
    the largest excursion of the same method's no-change curve in the examined windows
    (so the controls are typed static); 0 turns the calibration off."""

    def __post_init__(self) -> None:
        if self.smooth < 1 or self.phase_smooth < 1 or self.phase_tail < 1 or self.post < 0:
            raise ValueError("smooth, phase_smooth and phase_tail must be >= 1, post >= 0")
        if not 0 < self.metaphase_at < self.anaphase_at < 1:
            raise ValueError("need 0 < metaphase_at < anaphase_at < 1")
        if not 0 <= self.impulse_share <= 1:
            raise ValueError("impulse_share must be in [0, 1]")
        if self.entropy not in BASES:
            raise ValueError(f"entropy must be one of {', '.join(BASES)}")
        if self.snapshot_gap < 1:
            raise ValueError("snapshot_gap must be >= 1")
        if min(self.rise_k, self.rise_floor, self.slope_k, self.sustain_factor, self.control_margin) < 0:
            raise ValueError("rise_k, rise_floor, slope_k, sustain_factor and control_margin must be >= 0")

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]


def robust_sd(x: np.ndarray) -> float:
    """1.4826 * median absolute deviation of x (shape (N,),
    :func:`scipy.stats.median_abs_deviation`): the sd if x were normal, but unmoved by a
    few large values (such as the rise itself)."""
    from scipy.stats import median_abs_deviation

    a = np.asarray(x, dtype=np.float64).ravel()
    if a.size == 0:
        return 0.0
    return float(1.4826 * median_abs_deviation(a))


def noise_levels(smoothed: np.ndarray, window: int) -> tuple[float, float]:
    """Noise sd of a smoothed curve (shape (T,)) and of its per-episode derivative.

    The level noise is the robust sd of the curve about a trend ten times smoother
    (``TREND_FACTOR * window``), the slope noise the robust sd of its derivative. Both
    are measured on the curve itself, as episodes of one run are correlated and the
    noise does not shrink like 1/sqrt(window).
    """
    s = np.asarray(smoothed, dtype=np.float64)
    trend = smooth(s, TREND_FACTOR * window)
    return robust_sd(s - trend), robust_sd(derivative(s)[1:])


@dataclass(frozen=True)
class Phases:
    """Phase boundaries of a reference entropy curve: metaphase and anaphase starts."""

    metaphase_start: float
    anaphase_start: float
    initial: float
    final: float
    length: int

    def of(self, episode: float) -> str:
        """'i', 'ii' or 'iii' for an episode (past the reference's end: its last phase)."""
        if episode >= self.anaphase_start:
            return "iii"
        if episode >= self.metaphase_start:
            return "ii"
        return "i"


def learning_phases(reference: np.ndarray, params: ClassifyParams = ClassifyParams()) -> Phases:
    """Split a reference entropy curve (shape (T,), no change) into the three phases.

    With r the smoothed curve, H0 = r[0] and H_end the mean of its last ``phase_tail``
    episodes, learning progress is p(e) = (H0 - r[e]) / (H0 - H_end). The metaphase
    starts at the first e with p(e) >= metaphase_at, the anaphase at the first e with
    p(e) >= anaphase_at (inf if never, e.g. when the entropy did not fall).
    """
    r = smooth(reference, params.phase_smooth)
    h0 = float(r[0])
    h_end = float(r[-params.phase_tail:].mean())
    drop = h0 - h_end
    if not drop > 0:
        return Phases(np.inf, np.inf, h0, h_end, r.size)
    p = (h0 - r) / drop

    def first(at: float) -> float:
        idx = np.nonzero(p >= at)[0]
        return float(idx[0]) if idx.size else np.inf

    return Phases(first(params.metaphase_at), first(params.anaphase_at), h0, h_end, r.size)


@dataclass(frozen=True)
class Rise:
    """What :func:`find_rise` found after a change start (NaN fields when no rise)."""

    influenced: bool
    t_ec: float
    """First episode whose smoothed entropy stands more than ``threshold`` above its minimum since t_ES."""
    amount: float
    """Rise from that minimum to the following maximum in the examined window."""
    duration: float
    """Episodes between reaching 10% and 90% of that rise."""
    impulse_share: float
    """Share of the rise contributed by short fast bursts of dH."""
    impulsive: bool
    threshold: float
    slope_threshold: float


def excursion(entropy: np.ndarray, start: int, end: int, params: ClassifyParams = ClassifyParams()) -> float:
    """The largest rise of the smoothed curve above its running minimum in the window
    :func:`find_rise` examines, [start, end + post]: a threshold at or above it finds no
    rise there (0 for an empty window)."""
    s = smooth(np.asarray(entropy, dtype=np.float64), params.smooth)
    lo, hi = max(0, start), min(s.size, end + params.post + 1)
    if hi - lo < 2:
        return 0.0
    seg = s[lo:hi]
    return float((seg - np.minimum.accumulate(seg)).max())


def find_rise(entropy: np.ndarray, start: int, end: int,
              params: ClassifyParams = ClassifyParams(), rise_min: float = 0.0) -> Rise:
    """Look for the first significant entropy rise in [start, end + post].

    Args:
        entropy: mean entropy per episode over runs, shape (T,).
        start: the change start t_ES; end: the change end t_EE.
        rise_min: a smallest threshold besides the curve's own (the calibration on the
            no-change runs, :func:`calibrated_rise`).
    """
    h = np.asarray(entropy, dtype=np.float64)
    w = params.smooth
    s = smooth(h, w)
    d = derivative(s)
    sd_level, sd_slope = noise_levels(s, w)
    thr = max(params.rise_floor, params.rise_k * sd_level, float(rise_min))
    slope_thr = params.slope_k * sd_slope
    lo, hi = max(0, start), min(h.size, end + params.post + 1)
    none = Rise(False, np.nan, np.nan, np.nan, np.nan, False, thr, slope_thr)
    if hi - lo < 2:
        return none
    seg = s[lo:hi]
    runmin = np.minimum.accumulate(seg)
    over = np.nonzero(seg - runmin > thr)[0]
    if not over.size:
        return none
    x = int(over[0])
    a = int(np.argmin(seg[: x + 1]))
    b = x + int(np.argmax(seg[x:]))
    amount = float(seg[b] - seg[a])
    path = seg[a: b + 1] - seg[a]
    t10 = int(np.argmax(path >= 0.1 * amount))
    t90 = int(np.argmax(path >= 0.9 * amount))
    share = _impulse_share(d[lo + a + 1: lo + b + 1], slope_thr, params.sustain_factor * w)
    return Rise(True, float(lo + x), amount, float(t90 - t10 + 1), share,
                share >= params.impulse_share, thr, slope_thr)


def _impulse_share(d: np.ndarray, slope_thr: float, sustain: float) -> float:
    """Share of the gross rise sum(max(dH, 0)) carried by runs of dH > slope_thr shorter
    than ``sustain`` episodes. ``d``: dH over the rise, shape (N,)."""
    fast = d > slope_thr
    total, i = 0.0, 0
    while i < fast.size:
        if not fast[i]:
            i += 1
            continue
        j = i
        while j < fast.size and fast[j]:
            j += 1
        if j - i < sustain:
            total += float(d[i:j].sum())
        i = j
    gross = float(np.clip(d, 0.0, None).sum())
    return total / gross if gross > 0 else 0.0


@dataclass(frozen=True)
class Classification:
    """The type of a task under a method, e.g. '(a)(2)(iii)', and how it was reached."""

    label: str
    rise: Rise
    phase: str
    phases: Phases


def calibrated_rise(controls: list[np.ndarray], windows: list[tuple[int, int]],
                    params: ClassifyParams = ClassifyParams()) -> float:
    """The calibrated smallest rise: ``control_margin`` times the largest excursion of
    the no-change curves ``controls`` (each (T,)) over the examined ``windows`` (t_ES,
    t_EE), so that none of them is found to rise; 0 when the calibration is off."""
    if params.control_margin <= 0 or not controls or not windows:
        return 0.0
    return params.control_margin * max(excursion(c, s, e, params) for c in controls for s, e in windows)


def classify(entropy: np.ndarray, start: int, end: int, reference: np.ndarray,
             params: ClassifyParams = ClassifyParams(), rise_min: float = 0.0) -> Classification:
    """Classify one task: the mean entropy curve with a change from ``start`` to ``end``.

    Args:
        entropy: mean entropy per episode over runs, shape (T,).
        start, end: t_ES and t_EE.
        reference: the mean entropy curve of the same method without change, shape (T',).

    Returns:
        '(b)' when no rise is found; else '(a)(1|2)(i|ii|iii)' with the phase of t_EC.
    """
    phases = learning_phases(reference, params)
    rise = find_rise(entropy, start, end, params, rise_min)
    if not rise.influenced:
        return Classification("(b)", rise, "", phases)
    phase = phases.of(rise.t_ec)
    kind = "1" if rise.impulsive else "2"
    return Classification(f"(a)({kind})({phase})", rise, phase, phases)

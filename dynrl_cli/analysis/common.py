"""What every part of the analysis shares: the columns of a results table, the order of
detectors and change kinds, the metric parameters and the error for the user."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

from dynrl_cli.analysis.classify import ClassifyParams

#: Columns ``dynrl run`` writes (see ``experiment/store.py``).
REQUIRED = ("run_key", "method", "change_kind", "change_start", "change_duration", "seed",
            "episode", "steps", "detections", "truncated", "wall_end_x", "entropy")
#: Swept keys that repeat a base column; they do not split groups.
ALIASES = {"agent.method", "change.kind", "change.start_episode", "change.duration_episodes",
           "seeds", "seed", "config_hash", "detector"}
#: Columns that split groups only where they are not already given by the rest of a run's
#: group key (e.g. a sweep's ``variant`` that just names the detector).
MAYBE_REDUNDANT = ("variant", "detector.kind")
#: Detectors in the order of tables and figures; ``none`` is QL.
DETECTORS = ("none", "macd", "page_hinkley", "adwin", "oracle", "periodic")
#: The paper's two methods as (method, detector).
PAPER_PAIRS = {("QL", "none"), ("PD", "macd")}
#: Change kinds in the order of tables and figures.
KINDS = ("extend", "abrupt", "retract", "goal", "none")
from dynrl_cli.world.layout import DEFAULT_LAYOUT as DEFAULT_LAYOUT  # noqa: E402  the paper's room


class ResultsError(ValueError):
    """A results directory that cannot be analysed; the message is for the user."""


@dataclass(frozen=True)
class MetricParams:
    """Parameters of the summary metrics and figures (docs/metrics.md)."""

    smooth: int = 25
    """Moving-average window (episodes) of curves and of the curve-based metrics."""
    pre_window: int = 100
    """Episodes before the change that give the pre-change level."""
    tail: int = 100
    """Last episodes of a run that give the final level."""
    tol: float = 0.10
    """Recovery: the smoothed steps stay within (1 + tol) * reference."""
    window_post: int = 200
    """Episodes after the change (after t_EE for extend) that still belong to its window."""
    area_window: int = 1000
    """Episodes from the closure summed by the fixed-window areas (``area_window``...)."""
    n_boot: int = 2000
    """Bootstrap resamples for the summary intervals."""
    band_boot: int = 1000
    """Bootstrap resamples for the bands of the figures."""
    level: float = 0.95
    """Confidence level of intervals and bands."""
    seed: int = 0
    """Seed of the bootstrap generator."""
    greedy_steps: int = 400
    """Step limit of a greedy trajectory in fig1."""

    def __post_init__(self) -> None:
        if min(self.smooth, self.pre_window, self.tail, self.greedy_steps, self.area_window) < 1:
            raise ValueError("smooth, pre_window, tail, greedy_steps and area_window must be >= 1")
        if self.tol < 0 or self.window_post < 0:
            raise ValueError("tol and window_post must be >= 0")
        if self.n_boot < 1 or self.band_boot < 1 or not 0 < self.level < 1:
            raise ValueError("n_boot and band_boot must be >= 1, level in (0, 1)")


def parse_params(items: Sequence[str], metric: MetricParams, cls: ClassifyParams
                 ) -> tuple[MetricParams, ClassifyParams]:
    """Apply ``metric.NAME=VALUE`` / ``classify.NAME=VALUE`` overrides.

    Raises:
        ResultsError: unknown name or a value of the wrong type or range.
    """
    upd: dict[str, dict[str, Any]] = {"metric": {}, "classify": {}}
    targets: dict[str, Any] = {"metric": metric, "classify": cls}
    for item in items:
        key, sep, raw = item.partition("=")
        prefix, _, name = key.strip().partition(".")
        if not sep or prefix not in upd:
            raise ResultsError(f"--param {item!r}: expected metric.NAME=VALUE or classify.NAME=VALUE")
        types = {f.name: type(getattr(targets[prefix], f.name)) for f in fields(targets[prefix])}
        if name not in types:
            raise ResultsError(f"--param {key}: unknown; known: "
                               + ", ".join(f"{prefix}.{n}" for n in types))
        try:
            upd[prefix][name] = types[name](raw.strip())
        except ValueError:
            raise ResultsError(f"--param {key}: {raw!r} is not a {types[name].__name__}") from None
    try:
        return replace(metric, **upd["metric"]), replace(cls, **upd["classify"])
    except ValueError as exc:
        raise ResultsError(f"--param: {exc}") from None



def _order(names: Sequence[str], name: str) -> tuple[int, str]:
    return (names.index(name) if name in names else len(names), name)


def detector_order(name: str) -> tuple[int, str]:
    """Sort key of a detector name: the order of :data:`DETECTORS`, unknown names last."""
    return _order(DETECTORS, name)


def kind_order(name: str) -> tuple[int, str]:
    """Sort key of a change kind: the order of :data:`KINDS`, unknown kinds last."""
    return _order(KINDS, name)


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def one_blas_thread() -> bool:
    """Limit numpy's OpenBLAS to one thread, if it can be found (Linux); True if done.

    The analysis multiplies many small matrices (resample weights by ~20 runs): BLAS
    threads there only spin, which doubled ``dynrl plot``'s CPU time on two busy cores.
    The environment variable ``OPENBLAS_NUM_THREADS`` is read when numpy loads, which
    the CLI has done before a command runs; this sets the same at run time.
    """
    import ctypes

    try:
        with open("/proc/self/maps") as fh:
            libs = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ln.split()[-1].startswith("/")})
    except OSError:
        return False
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(1)
                return True
    return False

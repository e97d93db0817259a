"""``dynrl plot`` without the CLI, in one import: load a results directory, group its runs
into conditions, compute the summary of adaptation metrics and the classification. The
figures are built in :func:`dynrl_cli.analysis.figures.build_figures`.

The parts live in their own modules (:mod:`.common`, :mod:`.loading`, :mod:`.groups`,
:mod:`.tables`, :mod:`.classification`, :mod:`.rollout`); this module re-exports them.
"""

from __future__ import annotations

from dynrl_cli.analysis.classification import Typed, classification_rows, classify_groups, reference_for
from dynrl_cli.analysis.common import (
    ALIASES,
    DEFAULT_LAYOUT,
    DETECTORS,
    KINDS,
    MAYBE_REDUNDANT,
    PAPER_PAIRS,
    REQUIRED,
    MetricParams,
    ResultsError,
    detector_order,
    kind_order,
    parse_params,
)
from dynrl_cli.analysis.groups import Group, build_groups, condition_text, varying_conditions
from dynrl_cli.analysis.loading import Results, load_results
from dynrl_cli.analysis.rollout import greedy_trajectory
from dynrl_cli.analysis.tables import (
    INTERVAL_COLUMNS,
    change_window,
    detection_scores,
    format_ranking,
    format_table,
    ranking_rows,
    summarize,
    summary_row,
)

__all__ = [
    "ALIASES", "DEFAULT_LAYOUT", "DETECTORS", "INTERVAL_COLUMNS", "KINDS", "MAYBE_REDUNDANT", "PAPER_PAIRS",
    "REQUIRED", "Group", "MetricParams", "Results", "ResultsError", "Typed", "build_groups",
    "change_window", "classification_rows", "classify_groups", "condition_text", "detection_scores",
    "detector_order", "format_ranking", "format_table", "greedy_trajectory", "kind_order", "load_results",
    "parse_params", "ranking_rows", "reference_for", "summarize", "summary_row", "varying_conditions",
]

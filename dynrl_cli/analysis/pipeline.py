"""``dynrl plot`` part by part: the table is opened from its run index, and its groups
are processed one *part* at a time, the groups that share their swept values (and
layout), with the no-change runs they are measured against. A part's curves are read,
its rows, classification and figures computed and saved, and its curves dropped before
the next part is read, so memory follows the largest part, not the folder.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dynrl_cli.analysis import bootstrap, facts, figures, paired, tables
from dynrl_cli.analysis.classification import classification_rows, classify_groups
from dynrl_cli.analysis.classify import ClassifyParams
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.figures import DPI, PNG_COMPRESS, Job, save_figure
from dynrl_cli.analysis.groups import Group, borrowed, build_groups, parts, varying_conditions
from dynrl_cli.analysis.helper import CHILD_MIN_RUNS, Helper, draw_here

__all__ = ["CHILD_MIN_RUNS", "DPI", "PNG_COMPRESS", "Helper", "PlotTables", "Saver", "plot_all", "prefill_bands",
           "save_figure"]
from dynrl_cli.analysis.loading import Results


@dataclass
class PlotTables:
    """The tables of ``dynrl plot``, in group order."""

    summary: list[dict[str, Any]] = field(default_factory=list)
    paired: list[dict[str, Any]] = field(default_factory=list)
    ranking: list[dict[str, Any]] = field(default_factory=list)
    classification: list[dict[str, Any]] = field(default_factory=list)
    groups: list[Group] = field(default_factory=list)
    varying: list[str] = field(default_factory=list)


class Saver:
    """Saves the figures of ``dynrl plot`` as ``DIR/NAME.FMT`` and lists the files
    written, in drawing order (:attr:`written`), whichever process drew them."""

    def __init__(self, folder: Path, fmt: str, dpi: int = DPI) -> None:
        self.folder, self.fmt, self.dpi = folder, fmt, dpi
        self.written: list[str] = []

    def path(self, name: str) -> Path:
        return self.folder / f"{name}.{self.fmt}"

    def __call__(self, name: str, fig: Figure) -> None:
        save_figure(fig, self.path(name), self.dpi)
        self.written.append(self.path(name).name)


def plot_all(res: Results, mp: MetricParams, cp: ClassifyParams, log_y: bool,
             save: Callable[[str, Figure], None], notes: list[str], *, child: bool = False,
             helper: Helper | None = None) -> PlotTables:
    """Compute every table and figure of ``dynrl plot``; each figure goes to ``save`` as
    soon as it is drawn.

    Args:
        child: for a table of at least :data:`CHILD_MIN_RUNS` runs saved by a
            :class:`Saver`, use the helper processes (:class:`Helper`): one answers the
            geometry, ground truth and rollouts first, so this process loads neither numba
            nor Pymunk, the other draws figures alongside this one. The numbers and the
            bytes of the figures are the same either way.
        helper: helpers already started (``dynrl plot`` starts them before it imports
            Matplotlib); used only with ``child`` and a :class:`Saver`, and closed here.
    """
    use = child and len(res.run_names) >= CHILD_MIN_RUNS and isinstance(save, Saver)
    if use and helper is None:
        assert isinstance(save, Saver)
        helper = Helper.start(res, mp, cp, log_y, save.folder, save.fmt, save.dpi)
    elif not use and helper is not None:
        helper.close()
        helper = None
    try:
        with bootstrap.remembering():
            groups = build_groups(res, notes)
            early: dict[str, bool] = {}
            if helper is not None:
                helper.read_kept(res, groups, mp, cp)
                if groups:
                    prefill_bands(parts(groups)[0], mp, helper.answered)
                if not helper.answered():
                    helper.open()  # it starts on the core this process leaves idle while it waits
                if groups and isinstance(save, Saver):
                    early = draw_early(res, groups, mp, cp, log_y, save, helper.answered)
                if not helper.install():
                    helper = None
            return _plot_groups(res, groups, mp, cp, log_y, save, notes, helper, early)
    finally:
        if helper is not None:
            helper.close()


def draw_early(res: Results, groups: list[Group], mp: MetricParams, cp: ClassifyParams, log_y: bool, saver: Saver,
               stop: Callable[[], bool]) -> dict[str, bool]:
    """While the helper answers, draw the first part's figures that need no answer from it,
    until ``stop()``: each job is tried with :func:`facts.known_only`, and one that asks
    an unknown answer is left for later (the bands it computed are kept). Returns stem ->
    whether a figure was written, for the jobs done."""
    part = parts(groups)[0]
    done: dict[str, bool] = {}
    with facts.known_only():
        try:
            typed = classify_groups([*part, *borrowed(part, groups)], cp, res, [], only=part)
        except facts.NotYet:
            typed = None
        jobs = figures.figure_jobs(res, part, typed or [], mp, cp, log_y, varying=varying_conditions(groups),
                                   paper=figures.paper_only(groups), fig1=True)
        for name, build in jobs:
            if stop():
                break
            if typed is None and figures.needs_classification(name):
                continue
            try:
                fig = build()
            except facts.NotYet:
                continue
            done[name] = fig is not None
            if fig is not None:
                save_figure(fig, saver.path(name), saver.dpi)
    return done


def prefill_bands(part: Sequence[Group], mp: MetricParams, stop: Callable[[], bool]) -> int:
    """While the helper answers, compute the bootstrap bands the first part's curve figures
    will ask (steps of every group; detections and their cumulative sum of the groups
    with a detector), until ``stop()``; :func:`bootstrap.remembering` keeps them, so the
    figures, drawn later with the same inputs, find them. Returns how many were computed."""
    todo = [(g, "steps") for g in part]
    todo += [(g, what) for g in part if g.detector != "none" for what in ("detections", "cumulative")]
    n = 0
    for g, what in todo:
        if stop():
            break
        if what == "cumulative":
            bootstrap.curve_band(np.cumsum(g.detections, axis=1), 1, mp.band_boot, mp.level, mp.seed)
        elif what == "detections":  # fig. 4's binned rates
            bootstrap.curve_band(figures.detection_bins(g, figures.DETECTION_BIN), 1, mp.band_boot, mp.level,
                                 mp.seed)
        else:
            bootstrap.curve_band(getattr(g, what), mp.smooth, mp.band_boot, mp.level, mp.seed)
        n += 1
    return n


def _draw_part(index: int, jobs: list[Job], save: Callable[[str, Figure], None], helper: Helper | None,
               tables_first: Callable[[], None], early: dict[str, bool]) -> None:
    """Compute a part's tables (``tables_first``), then draw its figure jobs (those not
    drawn ``early``); with a drawing helper, it starts on the figures at once and both
    processes draw. The files are listed in job order whoever drew them."""
    if not isinstance(save, Saver):
        tables_first()
        draw_here(jobs, save)
        return
    saver = save
    todo = [(name, build) for name, build in jobs if name not in early]

    def here(name: str, fig: Figure) -> None:
        save_figure(fig, saver.path(name), saver.dpi)

    if helper is not None and helper.alive:
        # the helper takes figures from the back while this process computes the tables
        saved = helper.draw_part(index, todo, here, before=tables_first)
    else:
        tables_first()
        saved = draw_here(todo, here)
    saved.update(early)
    saver.written += [saver.path(name).name for name, _ in jobs if saved.get(name)]


def _plot_groups(res: Results, groups: list[Group], mp: MetricParams, cp: ClassifyParams, log_y: bool,
                 save: Callable[[str, Figure], None], notes: list[str], helper: Helper | None = None,
                 early: dict[str, bool] | None = None) -> PlotTables:
    out = PlotTables(groups=groups, varying=varying_conditions(groups))
    paper = figures.paper_only(groups)
    raw_notes: list[str] = []
    order = {id(g): i for i, g in enumerate(groups)}
    typed_all: list[tuple[int, dict[str, Any]]] = []
    summary: list[tuple[int, dict[str, Any]]] = []
    prows: list[tuple[int, int, dict[str, Any]]] = []
    for index, part in enumerate(parts(groups)):
        context = [*part, *borrowed(part, groups)]
        typed = classify_groups(context, cp, res, notes, only=part)

        def tables_of_part(part: list[Group] = part, context: list[Group] = context) -> None:
            rows = tables.summarize(res, part, mp, context=context, varying=out.varying, raw_notes=raw_notes)
            summary.extend((order[id(g)], r) for g, r in zip(part, rows, strict=True))
            # a change's paired rows go where its first group is (as for the whole table at once)
            first_of: dict[tuple[str, int, int], int] = {}
            for g in part:
                first_of.setdefault((g.kind, g.start, g.duration), order[id(g)])
            prows.extend((first_of.get((r["change_kind"], r["change_start"], r["change_duration"]), 0), i, r)
                         for i, r in enumerate(paired.paired_rows(res, part, mp, out.varying, adjusted=False)))

        # keep the rows, not the classifications: they hold the part's curves
        typed_all += [(order[id(t.group)], r) for t, r in zip(typed, classification_rows(typed, out.varying),
                                                               strict=True)]
        jobs = figures.figure_jobs(res, part, typed, mp, cp, log_y, varying=out.varying, paper=paper,
                                   fig1=index == 0)
        _draw_part(index, jobs, save, helper, tables_of_part, (early or {}) if index == 0 else {})
        del typed, jobs
        for g in context:
            g.release()
        bootstrap.forget()
    notes.extend(tables.merge_notes(raw_notes))
    notes[:] = list(dict.fromkeys(notes))  # a part repeats the classification's fallback note
    out.summary = [r for _, r in sorted(summary, key=lambda x: x[0])]
    out.paired = paired.adjust([r for *_, r in sorted(prows, key=lambda x: (x[0], x[1]))])
    out.ranking = tables.ranking_rows(out.summary, out.varying)
    out.classification = [r for _, r in sorted(typed_all, key=lambda x: x[0])]
    return out

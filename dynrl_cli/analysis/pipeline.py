"""``dynrl plot`` part by part: the table is opened from its run index, and its groups
are processed one *part* at a time, the groups that share their swept values (and
layout), with the no-change runs they are measured against. A part's curves are read,
its rows, classification and figures computed and saved, and its curves dropped before
the next part is read, so memory follows the largest part, not the folder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from dynrl_cli.analysis import bootstrap, figures, gather, paired, tables
from dynrl_cli.analysis.classification import classification_rows, classify_groups
from dynrl_cli.analysis.classify import ClassifyParams
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.figures import DPI, PNG_COMPRESS, save_figure
from dynrl_cli.analysis.groups import Group, borrowed, build_groups, parts, varying_conditions
from dynrl_cli.analysis.loading import Results

__all__ = ["DPI", "PNG_COMPRESS", "PlotTables", "Saver", "plot_all", "save_figure"]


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
             save: Callable[[str, Figure], None], notes: list[str]) -> PlotTables:
    """Compute every table and figure of ``dynrl plot``; each figure goes to ``save`` as
    soon as it is drawn. The world's facts come from the results' ``facts.json``; those
    it lacks (results written before facts were kept) are computed first and written
    there (:func:`dynrl_cli.analysis.gather.complete`, with a note)."""
    with bootstrap.remembering():
        groups = build_groups(res, notes)
        gather.complete(res, groups, mp, notes)
        return _plot_groups(res, groups, mp, cp, log_y, save, notes)


def _plot_groups(res: Results, groups: list[Group], mp: MetricParams, cp: ClassifyParams, log_y: bool,
                 save: Callable[[str, Figure], None], notes: list[str]) -> PlotTables:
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
        for name, build in jobs:
            fig = build()
            if fig is not None:
                save(name, fig)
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

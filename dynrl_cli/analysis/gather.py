"""Asking every question the analysis asks of the world, so that the results' facts
(:mod:`dynrl_cli.analysis.worldfacts`) hold every answer: at the end of ``dynrl run`` and
``dynrl sweep`` (:func:`write_for`), and in ``dynrl plot`` for results written without them
(:func:`complete`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dynrl_cli.analysis import adaptation as A
from dynrl_cli.analysis.classification import reachable_states
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.groups import Group, build_groups, parts
from dynrl_cli.analysis.loading import Results, load_results
from dynrl_cli.analysis.rollout import fig1_data
from dynrl_cli.analysis.worldfacts import FILE, save


def gather(res: Results, groups: Sequence[Group], mp: MetricParams, *, fig1_parts: str = "first") -> None:
    """Ask every question ``dynrl plot`` asks of ``groups``, so that ``res.facts`` holds
    every answer: each group's references, affected and reachable states, the wall's
    progress at its first run's snapshots, and fig. 1's rollouts (of the first part's
    source; with ``fig1_parts="all"``, of every part's, as the writing process does, so
    the folder read with others still has them)."""
    for g in groups:
        A.reference_of(res, g)
        res.optimal_lengths(g.kind, g.layout_path)
        res.affected(g.kind, g.layout_path)
        reachable_states(res, g)
        snap = res.snapshot(g.run_keys[0])
        if snap is not None:
            for e in snap["episodes"]:
                A.progress_at(g, int(e) + 1)
    if groups:
        split = parts(groups)
        for part in split if fig1_parts == "all" else split[:1]:
            fig1_data(res, part, mp.greedy_steps, mp.seed)


def write_for(folder: Path | str) -> Path | None:
    """In the process that ran the engine, at its end: compute the facts of ``folder``'s
    results that its file lacks and write them there. Returns the file (None when it had
    them all)."""
    res = load_results(folder)
    gather(res, build_groups(res), MetricParams(), fig1_parts="all")
    if not res.facts.computed:
        return None
    return save(res.path, res.facts)


def complete(res: Results, groups: Sequence[Group], mp: MetricParams, notes: list[str]) -> None:
    """In ``dynrl plot``: the facts the folders' files lack (results written before facts
    were kept, or asked with other parameters) are computed here, once, and written
    beside the results, with a note; with every fact in the files nothing is computed
    and the engine is not loaded."""
    gather(res, groups, mp)
    if not res.facts.computed:
        return
    try:
        path = save(res.path, res.facts, note="computed by dynrl plot for results written without them")
    except OSError as exc:
        notes.append(f"cannot write {res.path / FILE} ({exc.strerror or exc}): the world's facts were computed "
                     "here, and will be again by the next plot of this folder")
        return
    notes.append(f"the world's facts were computed here and written to {path}, so later plots of this "
                 "folder only read them")

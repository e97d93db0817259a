"""``dynrl plot`` part by part: the table is opened from its run index, and its groups
are processed one *part* at a time, the groups that share their swept values (and
layout), with the no-change runs they are measured against. A part's curves are read,
its rows, classification and figures computed and saved, and its curves dropped before
the next part is read, so memory follows the largest part, not the folder.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dynrl_cli.analysis import bootstrap, facts, figures, paired, tables
from dynrl_cli.analysis.classification import classification_rows, classify_groups
from dynrl_cli.analysis.classify import ClassifyParams
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.groups import Group, build_groups, varying_conditions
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


#: Runs from which ``plot_all(child=True)`` asks the world in a child process (below, the
#: child's start-up costs more than the memory it saves).
CHILD_MIN_RUNS = 50
#: Resolution of the saved figures (dots per inch).
DPI = 150


def save_figure(fig: Figure, path: Path, dpi: int = DPI) -> None:
    """Save ``fig`` (format from the suffix) and free its artists at once."""
    import gc

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    # a figure's reference cycles wait for the collector: run it now, cheap once the
    # libraries' objects are frozen (gc.freeze, in the CLI). Not fig.clear(): it clears
    # every axes first, which costs as much as creating them.
    gc.collect()


def _save_pickled(data: bytes, path: str, dpi: int) -> None:
    """In the child: save a pickled figure (the same bytes as saving it here)."""
    save_figure(pickle.loads(data), Path(path), dpi)


def _import_matplotlib() -> None:
    import matplotlib.backends.backend_agg  # noqa: F401


class Saver:
    """Saves the figures of ``dynrl plot`` as ``DIR/NAME.FMT``, optionally sharing the
    work with a helper process (:meth:`start`, which :func:`plot_all` calls for a large
    table): a figure goes to the helper, pickled, when the helper is idle, and is saved
    here otherwise. Saving is about half of the drawing's time, so on two cores the
    figures take about half as long; the bytes written are the same either way.
    """

    def __init__(self, folder: Path, fmt: str, dpi: int = DPI) -> None:
        self.folder, self.fmt, self.dpi = folder, fmt, dpi
        self.written: list[str] = []
        self.helped = 0  # figures the helper saved
        self._pool: Executor | None = None
        self._pending: tuple[Future[None], bytes, Path] | None = None

    def start(self) -> None:
        """Start the helper process (``spawn``: it loads only Matplotlib); without one,
        every figure is saved here."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        try:
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_import_matplotlib)
        except (OSError, RuntimeError):
            self._pool = None

    def close(self) -> None:
        """Wait for the helper's last figure and stop the helper."""
        try:
            self.finish()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def __call__(self, name: str, fig: Figure) -> None:
        path = self.folder / f"{name}.{self.fmt}"
        self.written.append(path.name)
        if self._pool is not None and (self._pending is None or self._pending[0].done()):
            self.finish()
        if self._pool is not None and self._pending is None:
            data = pickle.dumps(fig)
            try:
                self._pending = (self._pool.submit(_save_pickled, data, str(path), self.dpi), data, path)
                self.helped += 1
                return
            except RuntimeError:  # the helper's pool is broken or shut down
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
        save_figure(fig, path, self.dpi)

    def finish(self) -> None:
        """Wait for the figure the helper saves. Its error writing the file (an
        ``OSError``) is raised here; if the helper itself failed (it died, or could not
        unpickle), the figure is saved here and the helper is no longer used."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        fut, data, path = pending
        try:
            fut.result()
        except OSError:
            raise
        except Exception:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
            _save_pickled(data, str(path), self.dpi)


def parts(groups: Sequence[Group]) -> list[list[Group]]:
    """The groups split by swept values and layout, in group order."""
    out: dict[tuple[Any, ...], list[Group]] = {}
    for g in groups:
        out.setdefault((g.extras, str(g.layout_path or "")), []).append(g)
    return list(out.values())


def _borrowed(part: Sequence[Group], groups: Sequence[Group]) -> list[Group]:
    """No-change groups of other parts a part's classification falls back on: for each
    (method, detector) of the part without no-change runs of its own, the first such."""
    have = {(g.method, g.detector) for g in part if not g.changes}
    out = []
    for md in sorted({(g.method, g.detector) for g in part} - have):
        h = next((x for x in groups if not x.changes and (x.method, x.detector) == md), None)
        if h is not None:
            out.append(h)
    return out


def plot_all(res: Results, mp: MetricParams, cp: ClassifyParams, log_y: bool,
             save: Callable[[str, Figure], None], notes: list[str], *, child: bool = False) -> PlotTables:
    """Compute every table and figure of ``dynrl plot``; each figure goes to ``save`` as
    soon as it is drawn.

    Args:
        child: for a table of at least :data:`CHILD_MIN_RUNS` runs, ask the geometry,
            ground truth and rollouts in a child process first
            (:func:`start`), so this process loads neither numba
            nor Pymunk; the numbers are the same either way.
    """
    big = len(res.run_names) >= CHILD_MIN_RUNS
    fut = start(res.path, res.controls, mp, cp) if child and big else None
    saver = save if isinstance(save, Saver) and child and big else None
    if saver is not None:
        saver.start()
    try:
        with bootstrap.remembering():
            groups = build_groups(res, notes)
            if fut is not None and groups:
                prefill_bands(parts(groups)[0], mp, fut.done)
            collect(fut)
            return _plot_groups(res, groups, mp, cp, log_y, save, notes)
    finally:
        if saver is not None:
            saver.close()


def prefill_bands(part: Sequence[Group], mp: MetricParams, stop: Callable[[], bool]) -> int:
    """While the child answers, compute the bootstrap bands the first part's curve figures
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
        else:
            bootstrap.curve_band(getattr(g, what), mp.smooth, mp.band_boot, mp.level, mp.seed)
        n += 1
    return n


def _plot_groups(res: Results, groups: list[Group], mp: MetricParams, cp: ClassifyParams, log_y: bool,
                 save: Callable[[str, Figure], None], notes: list[str]) -> PlotTables:
    out = PlotTables(groups=groups, varying=varying_conditions(groups))
    paper = figures.paper_only(groups)
    raw_notes: list[str] = []
    first = True
    order = {id(g): i for i, g in enumerate(groups)}
    typed_all: list[tuple[int, dict[str, Any]]] = []
    summary: list[tuple[int, dict[str, Any]]] = []
    prows: list[tuple[int, int, dict[str, Any]]] = []
    for part in parts(groups):
        context = [*part, *_borrowed(part, groups)]
        rows = tables.summarize(res, part, mp, context=context, varying=out.varying, raw_notes=raw_notes)
        summary += [(order[id(g)], r) for g, r in zip(part, rows, strict=True)]
        # a change's paired rows go where its first group is (as for the whole table at once)
        first_of: dict[tuple[str, int, int], int] = {}
        for g in part:
            first_of.setdefault((g.kind, g.start, g.duration), order[id(g)])
        prows += [(first_of.get((r["change_kind"], r["change_start"], r["change_duration"]), 0), i, r)
                  for i, r in enumerate(paired.paired_rows(res, part, mp, out.varying, adjusted=False))]
        typed = classify_groups(context, cp, res, notes, only=part)
        # keep the rows, not the classifications: they hold the part's curves
        typed_all += [(order[id(t.group)], r) for t, r in zip(typed, classification_rows(typed, out.varying),
                                                               strict=True)]
        for name, fig in figures.build_figures(res, part, typed, mp, cp, log_y, varying=out.varying,
                                               paper=paper, fig1=first):
            save(name, fig)
        first = False
        del typed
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


# ---------------------------------------------------------------------------------------
# The child process that answers every question of dynrl plot first


def foresee(res: Any, groups: Sequence[Any], mp: Any, cp: Any) -> None:
    """Ask every question ``dynrl plot`` asks of ``groups``, so that :func:`dynrl_cli.analysis.facts.known` holds
    the answers: the references of each group, its affected and reachable states, the
    wall's progress at its first run's snapshots, and fig. 1's rollouts."""
    from dynrl_cli.analysis import adaptation as A
    from dynrl_cli.analysis.classification import reachable_states
    from dynrl_cli.analysis.figures import progress_at
    from dynrl_cli.analysis.rollout import fig1_data

    for g in groups:
        A.reference_of(res, g)
        res.optimal_lengths(g.kind, g.layout_path)
        res.affected(g.kind, g.layout_path)
        A.scale(res, g)
        reachable_states(res, g)
        snap = res.snapshot(g.run_keys[0])
        if snap is not None:
            for e in snap["episodes"]:
                progress_at(g, int(e) + 1)
    if groups:  # fig. 1 is drawn with the first part (dynrl_cli.analysis.pipeline.plot_all)
        fig1_data(res, parts(groups)[0], mp.greedy_steps, mp.seed)


def _child(out: str, controls: list[str], mp: Any, cp: Any) -> bytes:
    """In the child: open the same results, build the same groups, ask everything."""
    from dynrl_cli.analysis.groups import build_groups
    from dynrl_cli.analysis.loading import load_results

    res = load_results(out, controls)
    foresee(res, build_groups(res), mp, cp)
    return pickle.dumps(facts.known())


def start(out: str | Path, controls: Sequence[str | Path], mp: Any, cp: Any) -> Future[bytes] | None:
    """Compute :func:`foresee`'s answers in a fresh child process (``spawn``); None when
    no child can be started (then every answer is computed in-process)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    try:
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        fut = pool.submit(_child, str(out), [str(c) for c in controls], mp, cp)
    except (OSError, RuntimeError):
        return None
    pool.shutdown(wait=False)
    return fut


def collect(fut: Future[bytes] | None) -> bool:
    """Install the child's answers; False (and nothing installed) if it failed."""
    if fut is None:
        return False
    try:
        facts.install(pickle.loads(fut.result()))
    except Exception:  # the child died or raised: the answers are computed here instead
        return False
    return True

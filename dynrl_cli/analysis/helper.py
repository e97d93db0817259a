"""The helper processes of ``dynrl plot``: one answers the world's questions, one draws
figures.

The *answering* process (:func:`answer_for`) opens the same results, builds the same
groups and asks every question the plot will ask of the geometry, the ground truth and
the simulator (:func:`foresee`); it returns the memo of :mod:`dynrl_cli.analysis.facts`
and exits, so neither the drawing process nor the drawing helper ever loads numba or
Pymunk (about 70 MB). The *drawing* helper (:func:`init`, :func:`take_answers`,
:func:`draw`) is given those answers and then builds and saves any figure it is handed,
by part and file stem: the figure jobs are enumerated there exactly as in the drawing
process (:func:`dynrl_cli.analysis.figures.figure_jobs`), from the same groups and
classifications, so the figures are the same bytes whichever process draws them.

:class:`Helper` is the drawing process's side of both. Nothing here imports Matplotlib
before a figure is drawn, so ``dynrl plot`` starts the answering process first thing.
"""

from __future__ import annotations

import contextlib
import pickle
import threading
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dynrl_cli.analysis import facts

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.common import MetricParams
    from dynrl_cli.analysis.loading import Results

#: Runs from which ``dynrl plot`` uses the helper processes (below, their start-up costs
#: more than they save).
CHILD_MIN_RUNS = 50

#: A figure to draw: its file stem and the call that builds it (None: nothing to draw).
Job = tuple[str, "Callable[[], Figure | None]"]

_STATE: dict[str, Any] = {}


def foresee(res: Any, groups: Sequence[Any], mp: Any, cp: Any) -> None:
    """Ask every question ``dynrl plot`` asks of ``groups``, so that
    :func:`dynrl_cli.analysis.facts.known` holds the answers: the references of each
    group, its affected and reachable states, the wall's progress at its first run's
    snapshots, and fig. 1's rollouts."""
    from dynrl_cli.analysis import adaptation as A
    from dynrl_cli.analysis.classification import reachable_states
    from dynrl_cli.analysis.groups import parts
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
                A.progress_at(g, int(e) + 1)
    if groups:  # fig. 1 is drawn with the first part (the pipeline's plot_all)
        fig1_data(res, parts(groups)[0], mp.greedy_steps, mp.seed)


def answer_for(out: str, controls: list[str], mp: Any, cp: Any) -> bytes:
    """In the answering process: open the results, build the groups, ask everything;
    the pickled facts memo."""
    from dynrl_cli._jitcache import facts_folder
    from dynrl_cli.analysis.common import one_blas_thread
    from dynrl_cli.analysis.groups import build_groups
    from dynrl_cli.analysis.loading import load_results

    one_blas_thread()
    res = load_results(out, controls)
    with facts.persisting(facts_folder()):  # a room's answers are computed once per version of the sources
        foresee(res, build_groups(res, []), mp, cp)
    return pickle.dumps(facts.known())


def init(out: str, controls: list[str], mp: Any, cp: Any, log_y: bool, folder: str, fmt: str,
         dpi: int) -> None:
    """In the drawing helper, once: open the results and build the groups as the drawing
    process does; keep where and how figures are saved."""
    from dynrl_cli.analysis.common import one_blas_thread
    from dynrl_cli.analysis.groups import build_groups
    from dynrl_cli.analysis.loading import load_results

    one_blas_thread()
    res = load_results(out, controls)
    _STATE.clear()
    _STATE.update(res=res, groups=build_groups(res, []), mp=mp, cp=cp, log_y=log_y, folder=Path(folder),
                  fmt=fmt, dpi=dpi, part=None, jobs={})
    # the figures' libraries now, while the answers are being computed
    import matplotlib.backends.backend_agg  # noqa: F401

    import dynrl_cli.analysis.figures  # noqa: F401


def take_answers(data: bytes) -> None:
    """In the drawing helper: install the answering process's memo."""
    import gc

    facts.install(pickle.loads(data))
    gc.freeze()  # the libraries' objects: never garbage (as in the drawing process)


def _jobs_of(index: int) -> dict[str, Any]:
    """The figure jobs of part ``index``; the previous part's curves are dropped first."""
    if _STATE["part"] == index:
        return _STATE["jobs"]
    from dynrl_cli.analysis import figures
    from dynrl_cli.analysis.classification import classify_groups
    from dynrl_cli.analysis.groups import borrowed, parts, varying_conditions

    res, groups, mp, cp = _STATE["res"], _STATE["groups"], _STATE["mp"], _STATE["cp"]
    for g in groups:
        g.release()
    part = parts(groups)[index]
    context = [*part, *borrowed(part, groups)]
    typed = classify_groups(context, cp, res, [], only=part)
    jobs = figures.figure_jobs(res, part, typed, mp, cp, _STATE["log_y"], varying=varying_conditions(groups),
                               paper=figures.paper_only(groups), fig1=index == 0)
    _STATE.update(part=index, jobs=dict(jobs))
    return _STATE["jobs"]


def draw(index: int, name: str) -> bool:
    """In the helper: build figure ``name`` of part ``index`` and save it; False when it
    has nothing to show. A write error is raised as the ``OSError`` it is."""
    from dynrl_cli.analysis.figures import save_figure

    fig = _jobs_of(index)[name]()
    if fig is None:
        return False
    save_figure(fig, _STATE["folder"] / f"{name}.{_STATE['fmt']}", _STATE["dpi"])
    return True


# ---------------------------------------------------------------------------------------
# The drawing process's side


def _kept_answers() -> Path | None:
    """The folder of this version's kept answers when it holds some (likely, then, that
    every answer is there), else None."""
    from dynrl_cli._jitcache import facts_folder

    folder = facts_folder()
    return folder if folder is not None and any(folder.glob("*.pkl")) else None


def run_files(folders: Sequence[Path]) -> int:
    """How many run files the folders hold (their ``runs/*.parquet``), without opening any:
    whether a plot is large enough for the helpers, known before the table is read."""
    from dynrl_cli.experiment.store import RUNS

    n = 0
    for f in folders:
        with contextlib.suppress(OSError):
            n += sum(1 for e in (Path(f) / RUNS).iterdir() if e.name.endswith(".parquet"))
    return n


@contextlib.contextmanager
def _quiet_children() -> Iterator[None]:
    """Processes started within it ignore Ctrl-C (SIGINT is ignored across ``exec``): the
    drawing process alone handles it, stops them and exits; they print no traceback.
    Process pools start their process at the first task, so the first ``submit`` goes in
    here (from the main thread; elsewhere, nothing is changed)."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def draw_here(jobs: Sequence[Job], here: Callable[[str, Figure], None]) -> dict[str, bool]:
    """Build each job's figure in this process and give it to ``here``; stem -> whether a
    figure was drawn."""
    saved: dict[str, bool] = {}
    for name, build in jobs:
        fig = build()
        saved[name] = fig is not None
        if fig is not None:
            here(name, fig)
    return saved


def _spawn(initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()) -> Executor | None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    try:
        return ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=initializer,
                                   initargs=initargs)
    except (OSError, RuntimeError):
        return None


class Helper:
    """Both helper processes, from the drawing process.

    :meth:`start` spawns the answering process at once, unless this version's answers are
    kept on disk: then the drawing helper starts at once and :meth:`read_kept` reads the
    answers here (the answering process starts only if one is missing). :meth:`open`
    spawns the drawing helper (otherwise while this process waits for the answers: it
    starts on the core the wait leaves idle); :meth:`install` installs the answers here
    and hands them on.
    :meth:`draw_part` then draws a part's jobs here from the front and in the helper
    from the back, one at a time, fed by a thread so the helper never waits.

    A figure the helper fails to write raises its ``OSError`` here. If a helper itself
    fails (dies, raises), it is given up: its figures are drawn here and the answers it
    did not give are computed here, so the results never depend on it.
    """

    def __init__(self, spec: tuple[Any, ...]) -> None:
        self._spec: tuple[Any, ...] | None = spec  # the drawing helper's arguments, until it starts
        self._answers: Future[bytes] | None = None
        self._answering: Executor | None = None
        self._data: bytes | None = None  # the answers, when read here from the disk
        # the kept answers' folder and the answering process's arguments, while it is deferred
        self._deferred: tuple[Path, tuple[Any, ...]] | None = None
        self._pool: Executor | None = None
        self._error: OSError | None = None
        self.drawn = 0  # figures the drawing helper saved
        self.failure: BaseException | None = None  # why the helpers were given up, if they were

    @classmethod
    def start(cls, res: Results | tuple[Path, Sequence[Path]], mp: MetricParams, cp: ClassifyParams, log_y: bool,
              folder: Path, fmt: str, dpi: int) -> Helper:
        """Spawn the answering process on the results folder and its controls (``res``, or
        the two paths before they are opened); if it cannot be started, the answers are
        computed here."""
        path, controls = (res.path, res.controls) if not isinstance(res, tuple) else res
        where = (str(path), [str(c) for c in controls])
        helper = cls((*where, mp, cp, log_y, str(folder), fmt, dpi))
        kept = _kept_answers()
        if kept is not None:
            # this version's answers are on disk: likely all of them, read here once the
            # groups are built (:meth:`read_kept`); the drawing helper is needed at once
            helper._deferred = (kept, (*where, mp, cp))
            helper.open()
        else:
            helper._ask(*where, mp, cp)
        return helper

    def _ask(self, *args: Any) -> None:
        """Start the answering process."""
        self._answering = _spawn()
        if self._answering is not None:
            try:
                with _quiet_children():
                    self._answers = self._answering.submit(answer_for, *args)
            except RuntimeError:
                self._answering = None

    def read_kept(self, res: Results, groups: Sequence[Any], mp: MetricParams, cp: ClassifyParams) -> bool:
        """When the answering process was deferred: ask every question from the disk here
        (nothing is computed); if one is not there, start the answering process now.
        True when every answer was read."""
        if self._deferred is None:
            return False
        (kept, args), self._deferred = self._deferred, None
        try:
            with facts.persisting(kept), facts.known_only():
                foresee(res, groups, mp, cp)
        except facts.NotYet:
            self._ask(*args)
            return False
        self._data = pickle.dumps(facts.known())
        return True

    def answered(self) -> bool:
        """Whether the answers are there (or will not come)."""
        return self._data is not None or self._answers is None or self._answers.done()

    def open(self) -> None:
        """Spawn the drawing helper (once). Its process starts at once (a pool starts its
        process on the first task: here an empty one), so it is ready when the answers are."""
        if self._pool is None and self._spec is not None:
            self._pool = _spawn(init, self._spec)
            self._spec = None
            if self._pool is not None:
                try:
                    with _quiet_children():
                        self._pool.submit(int)
                except RuntimeError as exc:
                    self.stop(exc)

    def install(self) -> bool:
        """Wait for the answers and install them here and in the drawing helper; False
        (nothing installed, the answers are computed here, no drawing helper) if the
        answering process failed."""
        try:
            if self._data is not None:
                data = self._data
            elif self._answers is None:
                raise RuntimeError("no answering process")
            else:
                data = self._answers.result()
            facts.install(pickle.loads(data))
        except Exception as exc:
            self.stop(exc)
            return False
        finally:
            if self._answering is not None:
                self._answering.shutdown(wait=False)
                self._answering = None
        self.open()
        if self._pool is not None:
            try:
                self._pool.submit(take_answers, data)
            except RuntimeError as exc:
                self.stop(exc)
        return True

    @property
    def alive(self) -> bool:
        return self._pool is not None

    def _feed(self, index: int, todo: deque[Job], saved: dict[str, bool], failed: list[Job]) -> None:
        """The feeding thread: hand the helper the last job left until none is."""
        while self._pool is not None:
            try:
                name, build = todo.pop()
            except IndexError:
                return
            try:
                saved[name] = bool(self._pool.submit(draw, index, name).result())
                self.drawn += saved[name]
            except OSError as exc:
                self._error = exc
                return
            except BaseException as exc:  # the helper died or could not draw it: drawn here
                failed.append((name, build))
                self.stop(exc)
                return

    def draw_part(self, index: int, jobs: Sequence[Job], here: Callable[[str, Figure], None], *,
                  before: Callable[[], None] = lambda: None) -> dict[str, bool]:
        """Draw part ``index``'s ``jobs``: the helper takes them from the back at once,
        this process runs ``before`` (the part's tables), then takes them from the front
        and saves each with ``here``. Returns stem -> whether a figure was written."""
        todo: deque[Job] = deque(jobs)
        saved: dict[str, bool] = {}
        failed: list[Job] = []
        feeder = None
        if self._pool is not None:
            feeder = threading.Thread(target=self._feed, args=(index, todo, saved, failed), daemon=True)
            feeder.start()
        try:
            before()
            while True:
                if self._error is not None:
                    raise self._error
                try:
                    name, build = todo.popleft()
                except IndexError:
                    break
                fig = build()
                saved[name] = fig is not None
                if fig is not None:
                    here(name, fig)
        except BaseException:
            todo.clear()  # the helper draws nothing more (it finishes the figure it has)
            raise
        finally:
            if feeder is not None:
                feeder.join()
        if self._error is not None:
            raise self._error
        saved.update(draw_here(failed, here))
        return saved

    def stop(self, why: BaseException | None = None) -> None:
        """Give up the helpers (what they held is then done here); ``why`` is kept in
        :attr:`failure`."""
        if why is not None and self.failure is None:
            self.failure = why
        for pool in (self._pool, self._answering):
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._answering = None

    def close(self) -> None:
        """Stop both helpers, waiting for the drawing helper's last figure."""
        if self._answering is not None:
            self._answering.shutdown(wait=False, cancel_futures=True)
            self._answering = None
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

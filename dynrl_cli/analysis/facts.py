"""What the analysis asks of the world: the one door from ``analysis/`` to the geometry,
the ground truth, the change schedule and the simulator, each answer memoised.

Every such question (a shortest path, a change's references and closure episode, the
affected or reachable states, the wall's progress in an episode, fig. 1's rollouts) goes
through :func:`ask`, keyed by its arguments. The answers need numba's compiled geometry
and, for the rollouts, Pymunk: some 110 MB of libraries and most of a second to load.
``dynrl plot`` therefore asks them all in a child process first (:func:`start`), which
runs the very same functions on the same groups and sends back its memo; the drawing
process installs it (:func:`install`) and never loads numba or Pymunk. A question the
child did not foresee is answered in-process, so the numbers never depend on the child.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

_MEMO: dict[tuple[Hashable, ...], Any] = {}


def ask(what: str, key: tuple[Hashable, ...], compute: Callable[[], T]) -> T:
    """The memoised answer to question ``what`` with arguments ``key`` (``compute()`` once)."""
    k = (what, *key)
    if k not in _MEMO:
        _MEMO[k] = compute()
    return _MEMO[k]


def known() -> dict[tuple[Hashable, ...], Any]:
    """A copy of every answer so far."""
    return dict(_MEMO)


def install(answers: dict[tuple[Hashable, ...], Any]) -> None:
    """Add answers computed elsewhere (the child of :func:`start`)."""
    _MEMO.update(answers)


def forget() -> None:
    """Drop every answer (tests)."""
    _MEMO.clear()


def foresee(res: Any, groups: Sequence[Any], mp: Any, cp: Any) -> None:
    """Ask every question ``dynrl plot`` asks of ``groups``, so that :func:`known` holds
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
        from dynrl_cli.analysis.pipeline import parts

        fig1_data(res, parts(groups)[0], mp.greedy_steps, mp.seed)


def _child(out: str, controls: list[str], mp: Any, cp: Any) -> bytes:
    """In the child: open the same results, build the same groups, ask everything."""
    from dynrl_cli.analysis.groups import build_groups
    from dynrl_cli.analysis.loading import load_results

    res = load_results(out, controls)
    foresee(res, build_groups(res), mp, cp)
    return pickle.dumps(known())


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
        install(pickle.loads(fut.result()))
    except Exception:  # the child died or raised: the answers are computed here instead
        return False
    return True

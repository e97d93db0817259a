"""The adaptation metrics of a group against references common to every method of its
change: the optimum in effect per episode (geometry), the same seed's no-change run, and
one recovery level per change (docs/metrics.md, "The metrics").

A *change block* is every group with the same change (kind, start, duration) and swept
values: the methods and detectors compared on that change. Nothing here depends on a
group's own final level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis import worldfacts as W
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.groups import Group
from dynrl_cli.analysis.loading import Results
from dynrl_cli.analysis.reference import ChangeReference, change_reference


def block_key(g: Group) -> tuple[object, ...]:
    """The change a group is measured on: kind, start, duration and swept values."""
    return (g.kind, g.start, g.duration, g.extras, str(g.layout_path or ""))


def reference_of(res: Results, g: Group) -> ChangeReference:
    """Optimal steps before/after ``g``'s change and its closure episode (geometry), from
    the results' facts (:mod:`dynrl_cli.analysis.worldfacts`)."""
    lay = res.layout_of(g.layout_path)
    key = {"layout": res.facts.layout(lay), "kind": g.kind, "start": int(g.start), "duration": int(g.duration),
           "hold": int(g.hold), "radius_mm": W.num(res.radius), "step_mm": W.num(res.step_mm),
           "episodes": int(g.episodes)}
    return res.facts.answer(
        "reference", key,
        lambda: change_reference(lay, g.kind, g.start, g.duration, g.hold, res.radius, res.step_mm, g.episodes),
        lambda r: {"before_steps": W.num(r.before), "after_steps": W.num(r.after), "closure_episode": r.closure,
                   "reopen_episode": r.reopen},
        lambda a: ChangeReference(W.unnum(a["before_steps"]), W.unnum(a["after_steps"]), int(a["closure_episode"]),
                                  int(a["reopen_episode"])))


def optimum_curve(ref: ChangeReference, episodes: int) -> np.ndarray:
    """(T,) the fewest steps the analysis allows in each episode (:meth:`ChangeReference.optimum`)."""
    e = np.arange(episodes)
    return np.where((e >= ref.closure) & (e < ref.reopen), ref.after, ref.before)


def control_of(g: Group, groups: Sequence[Group]) -> Group | None:
    """The no-change runs of ``g``'s method and detector with its swept values (the one at
    ``g``'s nominal start if there are several), or None."""
    if not g.changes:
        return None
    cands = [h for h in groups if not h.changes and h.method == g.method and h.detector == g.detector
             and h.extras == g.extras and h.layout_path == g.layout_path]
    if not cands:
        return None
    return next((h for h in cands if h.start == g.start), cands[0])


def closed_kind(g: Group) -> str | None:
    """The kind of the post-change-room control of ``g``'s change: ``abrupt`` (the wall at
    its final length from episode 0) for the wall changes, ``goal`` (the moved goal from
    episode 0) for a moved goal; None for a retract, whose room returns, and no change."""
    if not g.changes or g.closed_room:
        return None
    return {"extend": "abrupt", "abrupt": "abrupt", "goal": "goal"}.get(g.kind)


def closed_controls(g: Group, groups: Sequence[Group]) -> list[Group]:
    """The post-change-room controls of ``g``'s change in ``groups`` (:attr:`Group.closed_room`,
    the same final room and swept values), QL's (detector ``none``) first."""
    kind = closed_kind(g)
    if kind is None:
        return []
    cands = [h for h in groups if h.closed_room and h.kind == kind and h.extras == g.extras
             and h.layout_path == g.layout_path]
    return sorted(cands, key=lambda h: (h.detector != "none", h.method))


def closed_control_of(g: Group, groups: Sequence[Group]) -> Group | None:
    """The one post-change-room control every method of ``g``'s change is measured
    against: QL's when the table has it, else the first (None without any)."""
    c = closed_controls(g, groups)
    return c[0] if c else None


def scale(res: Results, g: Group) -> float:
    """rho: a level in the room before the change carried over to the room the runs end in
    (the ratio of the shortest paths after / before; 1 without a change, or when a retract
    has returned by the last episode)."""
    if not g.changes:
        return 1.0
    if g.kind == "retract" and g.start + 2 * g.duration + g.hold < g.episodes:
        return 1.0
    before_l, after_l = res.optimal_lengths(g.kind, g.layout_path)
    return after_l / before_l if before_l > 0 and math.isfinite(after_l) else 1.0


@dataclass(frozen=True)
class RecoveryLevel:
    """The level every group of one change block must come back to (within tol)."""

    level: float
    basis: str
    """``post-change control final level (QL)`` (or its method), else ``no-change final
    level x rho`` or ``pre-change level x rho (QL)`` / ``(all)``."""


def recovery_levels(res: Results, groups: Sequence[Group], p: MetricParams
                    ) -> dict[tuple[object, ...], RecoveryLevel]:
    """One recovery level per change block, common to all its groups.

    With a post-change-room control of the change in the table (:func:`closed_control_of`:
    the same seeds learning the changed room from episode 0, QL's preferred): its final
    level (last ``tail`` episodes of the smoothed mean curve), what an agent settles at
    in that room. Otherwise, with no-change runs of the block's swept values: rho times
    their pooled final level (an extrapolation: it ignores that the changed room may be
    harder to learn to the same precision). Otherwise rho times the pre-change level of
    the block's QL runs (detector ``none``), or of all its runs if it has no QL.
    A post-change-room control itself gets no level.
    """
    out: dict[tuple[object, ...], RecoveryLevel] = {}
    for g in groups:
        k = block_key(g)
        if not g.changes or g.closed_room or k in out:
            continue
        closed = closed_control_of(g, groups)
        if closed is not None:
            f = float(M.final_level(M.smooth(closed.steps.mean(0), p.smooth), p.tail))
            who = "QL" if closed.detector == "none" else f"{closed.method} {closed.detector}"
            out[k] = RecoveryLevel(f, f"post-change control final level ({who})")
            continue
        rho = scale(res, g)
        ctl = [h for h in groups if not h.changes and h.extras == g.extras and h.layout_path == g.layout_path]
        if ctl:
            t = min(h.episodes for h in ctl)
            pooled = np.concatenate([h.steps[:, :t] for h in ctl])
            f = float(M.final_level(M.smooth(pooled.mean(0), p.smooth), p.tail))
            out[k] = RecoveryLevel(rho * f, "no-change final level x rho")
            continue
        block = [h for h in groups if block_key(h) == k]
        ql = [h for h in block if h.detector == "none"]
        use = ql or block
        t = min(h.episodes for h in use)
        pooled = np.concatenate([h.steps[:, :t] for h in use])
        pre = float(M.pre_change_level(pooled.mean(0), g.start, p.pre_window))
        out[k] = RecoveryLevel(rho * pre, "pre-change level x rho (" + ("QL)" if ql else "all)"))
    return out


def run_area(g: Group, ref: ChangeReference) -> np.ndarray:
    """(R,) per run: sum over episodes e >= t_ES of max(0, steps - optimum_e)."""
    return M.excess_over(g.steps, g.start, optimum_curve(ref, g.episodes))


def run_area_vs_control(g: Group, ctl: Group | None) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, values): per common seed, the sum over e >= t_ES of steps minus the same
    seed's no-change steps (cut to the shorter run); empty without a control."""
    if ctl is None:
        return np.array([], dtype=int), np.array([])
    from dynrl_cli.analysis.stats import common_seeds

    ia, ib = common_seeds(g.seeds, ctl.seeds)
    t = min(g.episodes, ctl.episodes)
    return g.seeds[ia], M.excess_vs(g.steps[ia, :t], ctl.steps[ib, :t], g.start)


def closure_window(g: Group, ref: ChangeReference, width: int) -> tuple[int, int]:
    """Episodes [closure, closure + width) of ``g``'s change, cut to its runs (empty when
    the closure is not within them)."""
    lo = min(int(ref.closure), g.episodes)
    return lo, min(lo + int(width), g.episodes)


def run_area_window(g: Group, ref: ChangeReference, width: int) -> np.ndarray:
    """(R,) per run: sum over the ``width`` episodes from the closure of max(0, steps -
    optimum): the area over a fixed window, the same length for every change start (NaN
    when the window is not complete within the runs)."""
    lo, hi = closure_window(g, ref, width)
    if hi - lo < width:
        return np.full(len(g.run_keys), np.nan)
    o = optimum_curve(ref, g.episodes)
    return np.asarray(np.clip(g.steps[:, lo:hi] - o[lo:hi], 0.0, None).sum(axis=1))


def run_area_window_vs_closed(g: Group, closed: Group | None, ref: ChangeReference, width: int
                              ) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, values): per common seed, the sum over the ``width`` episodes from the
    closure of steps minus the same seed's post-change-room control at the same episode:
    what having learned the old room first costs against learning the changed room from
    the start (empty without a control, or when the window is not complete)."""
    if closed is None:
        return np.array([], dtype=int), np.array([])
    from dynrl_cli.analysis.stats import common_seeds

    lo, hi = closure_window(g, ref, width)
    if hi - lo < width or closed.episodes < hi:
        return np.array([], dtype=int), np.array([])
    ia, ib = common_seeds(g.seeds, closed.seeds)
    return g.seeds[ia], np.asarray((g.steps[ia, lo:hi] - closed.steps[ib, lo:hi]).sum(axis=1), dtype=np.float64)


def run_final(g: Group, p: MetricParams) -> np.ndarray:
    """(R,) per run: mean steps of its last ``tail`` episodes."""
    return np.asarray(M.final_level(g.steps, p.tail), dtype=np.float64)


def progress_at(g: Group, episode: int) -> float:
    """The changing wall's progress in ``episode`` of ``g``'s runs, from the results'
    facts (the schedule is compiled: computing it loads numba)."""
    def compute() -> float:
        from dynrl_cli.world.schedule import progress

        return float(progress(g.kind, episode, g.start, g.duration, g.hold))

    if g.source is None:
        return compute()
    key = {"kind": g.kind, "episode": int(episode), "start": int(g.start), "duration": int(g.duration),
           "hold": int(g.hold)}
    return float(g.source.facts.answer("progress", key, compute, W.num, W.unnum))

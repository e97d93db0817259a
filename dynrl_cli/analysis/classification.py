"""The classification of every group: the entropy curve it is read from, its reference
curve, its type and its table rows.

The entropy is taken over a fixed set of states (docs/metrics.md, "Which entropy"):

- ``all``: every state the agent can stand in and reach the goal from (outside the goal),
- ``affected``: the ground-truth affected states of the change,
- ``visited``: the recorded ``entropy`` column, the mean over the states visited in each
  episode (it mixes where the agent goes with how sure it is; kept as an alternative).

The fixed-set entropies are computed from the Q-tables in the runs' snapshots (the
Boltzmann policy at temperature ``agent.tau``), linearly interpolated between snapshot
episodes; they need snapshots at least every ``classify.snapshot_gap`` episodes (set
``record.snapshot_episodes``). Without them the classification falls back to ``visited``
and says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis import worldfacts as W
from dynrl_cli.analysis.classify import BASES, Classification, ClassifyParams, calibrated_rise, classify, find_rise
from dynrl_cli.analysis.groups import Group
from dynrl_cli.analysis.loading import Results


@dataclass
class Typed:
    """A group's classification with the curves and reference it used."""

    group: Group
    result: Classification
    reference: np.ndarray
    reference_text: str
    curves: np.ndarray | None = None
    """(R, T) the per-run entropy curves classified (the group's ``entropy`` if None)."""
    basis: str = "visited"
    """Which entropy: ``all``, ``affected`` or ``visited`` (:data:`classify.BASES`)."""
    others: dict[str, str] | None = None
    """The type under each other basis the data allow."""
    calibration: Calibration | None = None
    """The no-change calibration of the rise threshold (None without no-change runs)."""

    @property
    def data(self) -> np.ndarray:
        return self.group.entropy if self.curves is None else self.curves


def reachable_states(res: Results, g: Group) -> np.ndarray:
    """(S,) bool: states the agent can stand in and reach the goal from, before the change."""
    lay, r, step = res.layout_of(g.layout_path), res.radius, res.step_mm

    def compute() -> np.ndarray:
        from dynrl_cli.world.groundtruth import optimal_actions

        return np.asarray(optimal_actions(lay, 0.0, r, step) >= 0)

    return res.facts.answer("reachable", {"layout": res.facts.layout(lay), "radius_mm": W.num(r),
                                          "step_mm": W.num(step)}, compute, W.encode_mask, W.decode_mask)


def _tau(res: Results) -> float:
    for node in (res.config.get("config"), res.config.get("base"), res.config):
        if isinstance(node, dict) and isinstance(node.get("agent"), dict) and "tau" in node["agent"]:
            return float(node["agent"]["tau"])
    return 0.1


def entropy_curves(res: Results, g: Group, basis: str, max_gap: int) -> np.ndarray | None:
    """(R, T) per-run mean policy entropy over the states of ``basis``, from the snapshots;
    None when a run lacks snapshots every ``max_gap`` episodes (or the basis is empty)."""
    if basis == "visited":
        return g.entropy
    states = reachable_states(res, g) if basis == "all" else res.affected(g.kind, g.layout_path)
    if not states.any():
        return None
    tau, t = _tau(res), g.episodes
    out = np.empty((len(g.run_keys), t))
    for r, key in enumerate(g.run_keys):
        snap = res.snapshot(key)
        if snap is None:
            return None
        eps = np.asarray(snap["episodes"], dtype=np.int64)
        eps_in = eps[eps < t]
        if eps_in.size < 2 or np.diff(np.r_[0, eps_in, t - 1]).max() > max_gap:
            return None
        h = M.policy_entropy(np.asarray(snap["q"])[: eps_in.size][:, states], tau).mean(axis=1)
        out[r] = np.interp(np.arange(t), eps_in, h)
    return out


def reference_for(g: Group, groups: Sequence[Group], curves: dict[int, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, str]:
    """The no-change entropy curve (T',) of ``g``'s method and detector, and where it came from.

    No-change runs of the same method, detector and condition are preferred, then of the
    same method and detector alone; otherwise the pre-change part of their latest change
    (of the same change kind and condition first). ``curves``: per-run entropy curves by
    ``id`` of a group (the group's ``entropy`` column where missing).
    """
    def data(h: Group) -> np.ndarray:
        return (curves or {}).get(id(h), h.entropy)

    mine = [h for h in groups if h.method == g.method and h.detector == g.detector]
    same = [h for h in mine if not h.changes]
    for cand in ([h for h in same if h.condition == g.condition], same):
        if cand:
            return data(cand[0]).mean(0), "no-change runs"
    latest = max((h for h in mine if h.changes),
                 key=lambda h: (h.condition == g.condition, h.kind == g.kind, h.start))
    cut = max(1, min(latest.start, latest.episodes))
    return data(latest).mean(0)[:cut], f"pre-change part of change at {latest.start}"


@dataclass(frozen=True)
class Calibration:
    """The rise threshold calibrated on the no-change runs of a method (docs/metrics.md)."""

    rise_min: float
    """The smallest rise the classification accepts: ``control_margin`` times the largest
    excursion of the no-change mean curve in the examined windows."""
    windows: int
    """Windows the no-change curve was examined in (one per change start, and its own)."""
    false_positive: float
    """Share of those windows in which the *uncalibrated* thresholds find a rise in the
    no-change curve: the false-positive rate the calibration removes."""
    false_positive_heldout: float
    """The calibrated thresholds' false-positive rate out of sample: calibrated on half
    the no-change runs (by seed parity), tested on the other half's mean curve, both ways."""


def calibrate(control: np.ndarray, windows: list[tuple[int, int]], p: ClassifyParams) -> Calibration:
    """The calibration of one method's no-change runs ``control`` (R, T) over ``windows``."""
    mean = control.mean(0)
    rise_min = calibrated_rise([mean], windows, p)
    fp = float(np.mean([find_rise(mean, s, e, p).influenced for s, e in windows])) if windows else float("nan")
    held = float("nan")
    if control.shape[0] >= 4 and p.control_margin > 0:
        halves = [control[0::2].mean(0), control[1::2].mean(0)]
        flags = [find_rise(halves[1 - i], s, e, p, calibrated_rise([halves[i]], windows, p)).influenced
                 for i in (0, 1) for s, e in windows]
        held = float(np.mean(flags))
    return Calibration(rise_min, len(windows), fp, held)


def _window(g: Group) -> tuple[int, int]:
    start = g.start if g.changes else min(g.start, g.episodes)
    return start, (g.end if g.changes else start + g.duration)


def classify_groups(groups: Sequence[Group], p: ClassifyParams, res: Results | None = None,
                    notes: list[str] | None = None, only: Sequence[Group] | None = None) -> list[Typed]:
    """Classify every group (of ``only``, with references from ``groups``) on the entropy
    basis ``p.entropy`` (falling back to ``visited`` when the snapshots do not allow
    it), and give each group's type under the other bases the data allow."""
    per: dict[str, dict[int, np.ndarray]] = {"visited": {id(g): g.entropy for g in groups}}
    if res is not None:
        for basis in BASES:
            if basis == "visited":
                continue
            got = {id(g): entropy_curves(res, g, basis, p.snapshot_gap) for g in groups}
            # a change's affected states are not defined for no-change groups: they borrow none
            need = [g for g in groups if basis == "all" or g.changes]
            if need and all(got[id(g)] is not None for g in need):
                per[basis] = {k: v for k, v in got.items() if v is not None}
    basis = p.entropy if p.entropy in per else "visited"
    if basis != p.entropy and notes is not None:
        notes.append(f"classification: entropy over {p.entropy} states needs snapshots at least every "
                     f"{p.snapshot_gap} episodes (record.snapshot_episodes); using the mean over "
                     "visited states instead")
    cals: dict[tuple[str, str, str, object], Calibration | None] = {}

    def calibration(g: Group, b: str) -> Calibration | None:
        key = (b, g.method, g.detector, g.condition)
        if key not in cals:
            ctl = next((h for h in groups if not h.changes and (h.method, h.detector, h.condition)
                        == (g.method, g.detector, g.condition)), None)
            if ctl is None or id(ctl) not in per[b]:
                cals[key] = None
            else:
                wins = sorted({_window(h) for h in groups if h.changes and not h.closed_room
                               and (h.method, h.detector, h.condition) == key[1:]} | {_window(ctl)})
                cals[key] = calibrate(per[b][id(ctl)], wins, p)
        return cals[key]

    def rise_min(g: Group, b: str) -> float:
        c = calibration(g, b)
        return c.rise_min if c is not None else 0.0

    out = []
    for g in (groups if only is None else only):
        start, end = _window(g)
        curves = per[basis].get(id(g), g.entropy)
        ref, text = reference_for(g, groups, per[basis])
        others: dict[str, str] = {}
        for b, cur in per.items():
            if b != basis and id(g) in cur:
                r2, _ = reference_for(g, groups, cur)
                others[b] = classify(cur[id(g)].mean(0), start, end, r2, p, rise_min(g, b)).label
        out.append(Typed(g, classify(curves.mean(0), start, end, ref, p, rise_min(g, basis)), ref, text, curves,
                         basis, others, calibration(g, basis)))
    return out


def classification_rows(typed: Sequence[Typed], varying: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    for t in typed:
        g, c = t.group, t.result
        r: dict[str, Any] = {"method": g.method, "detector": g.detector, "change_kind": g.kind,
                             "change_start": g.start, "change_duration": g.duration}
        r.update({n: v for n, v in g.condition if n in varying and n != "change_duration"})
        r.update({
            "type": (f"{c.label} (control: changed room from episode 0)" if g.closed_room
                     else c.label if g.changes else f"{c.label} (control: no change)"),
            "entropy_basis": t.basis,
            "influence": "a" if c.rise.influenced else "b",
            "process": ("1" if c.rise.impulsive else "2") if c.rise.influenced else "",
            "phase": c.phase,
            "t_ec": c.rise.t_ec, "rise": c.rise.amount, "rise_duration": c.rise.duration,
            "impulse_share": c.rise.impulse_share, "rise_threshold": c.rise.threshold,
            "slope_threshold": c.rise.slope_threshold,
            "metaphase_start": c.phases.metaphase_start, "anaphase_start": c.phases.anaphase_start,
            "phase_reference": t.reference_text,
            "rise_calibrated": t.calibration.rise_min if t.calibration else float("nan"),
            "control_windows": t.calibration.windows if t.calibration else 0,
            "control_false_positive": t.calibration.false_positive if t.calibration else float("nan"),
            "control_false_positive_heldout": t.calibration.false_positive_heldout if t.calibration
            else float("nan"),
        })
        for b in BASES:
            r[f"type_{b}"] = c.label if b == t.basis else (t.others or {}).get(b, "")
        rows.append(r)
    return rows

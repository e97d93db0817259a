"""The classification of every group: its reference curve, type and table rows."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynrl_cli.analysis.classify import Classification, ClassifyParams, classify
from dynrl_cli.analysis.groups import Group


@dataclass
class Typed:
    """A group's classification with the reference it used."""

    group: Group
    result: Classification
    reference: np.ndarray
    reference_text: str


def reference_for(g: Group, groups: Sequence[Group]) -> tuple[np.ndarray, str]:
    """The no-change entropy curve (T',) of ``g``'s method and detector, and where it came from.

    No-change runs of the same method, detector and condition are preferred, then of the
    same method and detector alone; otherwise the pre-change part of their latest change
    (of the same change kind and condition first).
    """
    mine = [h for h in groups if h.method == g.method and h.detector == g.detector]
    same = [h for h in mine if not h.changes]
    for cand in ([h for h in same if h.condition == g.condition], same):
        if cand:
            return cand[0].entropy.mean(0), "no-change runs"
    latest = max((h for h in mine if h.changes),
                 key=lambda h: (h.condition == g.condition, h.kind == g.kind, h.start))
    cut = max(1, min(latest.start, latest.episodes))
    return latest.entropy.mean(0)[:cut], f"pre-change part of change at {latest.start}"


def classify_groups(groups: Sequence[Group], p: ClassifyParams) -> list[Typed]:
    out = []
    for g in groups:
        ref, text = reference_for(g, groups)
        start = g.start if g.changes else min(g.start, g.episodes)
        end = g.end if g.changes else start + g.duration
        out.append(Typed(g, classify(g.entropy.mean(0), start, end, ref, p), ref, text))
    return out


def classification_rows(typed: Sequence[Typed], varying: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    for t in typed:
        g, c = t.group, t.result
        r: dict[str, Any] = {"method": g.method, "detector": g.detector, "change_kind": g.kind,
                             "change_start": g.start, "change_duration": g.duration}
        r.update({n: v for n, v in g.condition if n in varying and n != "change_duration"})
        r.update({
            "type": c.label if g.changes else f"{c.label} (control: no change)",
            "influence": "a" if c.rise.influenced else "b",
            "process": ("1" if c.rise.impulsive else "2") if c.rise.influenced else "",
            "phase": c.phase,
            "t_ec": c.rise.t_ec, "rise": c.rise.amount, "rise_duration": c.rise.duration,
            "impulse_share": c.rise.impulse_share, "rise_threshold": c.rise.threshold,
            "slope_threshold": c.rise.slope_threshold,
            "metaphase_start": c.phases.metaphase_start, "anaphase_start": c.phases.anaphase_start,
            "phase_reference": t.reference_text,
        })
        rows.append(r)
    return rows


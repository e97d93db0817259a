"""Grouping the runs of a results table into conditions (method, detector, change, swept values)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.analysis.common import DETECTORS, KINDS, PAPER_PAIRS, _fmt, _order
from dynrl_cli.analysis.loading import Results


@dataclass
class Group:
    """The runs of one condition: (method, change kind, start, duration, swept values)."""

    method: str
    kind: str
    start: int
    duration: int
    extras: tuple[tuple[str, str], ...]
    seeds: np.ndarray
    run_keys: list[str]
    steps_: np.ndarray | None = None
    """(R, T) steps per episode, when given (else read on first use, :attr:`steps`)."""
    detections_: np.ndarray | None = None
    truncated_: np.ndarray | None = None
    entropy_: np.ndarray | None = None
    detector: str = "macd"
    """The detector (``"none"`` for QL)."""
    hold: int = 500
    """``change.hold_episodes`` (retract)."""
    layout_path: Path | None = None
    """The runs' layout file when it is not the results' one (:attr:`Results.run_layout`)."""
    n_episodes: int = 0
    """Episodes of the group (its shortest run); 0: from the arrays."""
    source: Results | None = field(default=None, repr=False)
    """Where the curves are read from when they are not given."""

    def _curve(self, name: str) -> np.ndarray:
        v = getattr(self, name + "_")
        if v is None:
            if self.source is None:
                raise ValueError(f"group {self.method} {self.kind} {self.start} has no {name} data")
            got = self.source.curves(self.run_keys, self.episodes)
            self.steps_, self.detections_ = got["steps"], got["detections"]
            self.truncated_, self.entropy_ = got["truncated"], got["entropy"]
            v = getattr(self, name + "_")
        return np.asarray(v)

    @property
    def steps(self) -> np.ndarray:
        """(R, T) steps per episode."""
        return self._curve("steps")

    @property
    def detections(self) -> np.ndarray:
        """(R, T) detections per episode."""
        return self._curve("detections")

    @property
    def truncated(self) -> np.ndarray:
        """(R, T) bool."""
        return self._curve("truncated")

    @property
    def entropy(self) -> np.ndarray:
        """(R, T) mean normalised policy entropy over the visited states."""
        return self._curve("entropy")

    def release(self) -> None:
        """Forget the curves read (they are read again when needed)."""
        if self.source is not None:
            self.steps_ = self.detections_ = self.truncated_ = self.entropy_ = None

    @property
    def end(self) -> int:
        """t_EE, the episode the change is complete: t_ES for the one-episode changes
        (abrupt, goal), else t_ES + duration (for retract: the end of the extension)."""
        return self.start if self.kind in ("abrupt", "goal") else self.start + self.duration

    @property
    def changes(self) -> bool:
        return self.kind != "none"

    @property
    def closed_room(self) -> bool:
        """Whether this is a *post-change-room control*: the room as it is after the change
        from episode 0 (``abrupt`` or ``goal`` with t_ES = 0), the reference of what an
        agent settles at in the changed room (docs/metrics.md, "The references")."""
        return self.kind in ("abrupt", "goal") and self.start == 0

    @property
    def episodes(self) -> int:
        return self.n_episodes if self.n_episodes else int(self.steps.shape[1])

    @property
    def condition(self) -> tuple[tuple[str, str], ...]:
        """What splits figures: the duration and the swept values."""
        return (("change_duration", str(self.duration)),) + self.extras

    @property
    def paper(self) -> bool:
        """Whether this is one of the paper's methods (QL, or PD with its MACD detector)."""
        return (self.method, self.detector) in PAPER_PAIRS

    def change_label(self) -> str:
        if not self.changes:
            return "no change"
        if self.closed_room:
            return "changed room from episode 0" if self.kind == "abrupt" else "moved goal from episode 0"
        return f"change at {self.start}" if self.kind == "extend" else f"{self.kind} change at {self.start}"

    def sort_key(self) -> tuple[Any, ...]:
        return (self.method, _order(DETECTORS, self.detector), self.extras, self.duration,
                not self.changes, _order(KINDS, self.kind), self.start)



def build_groups(res: Results, notes: list[str] | None = None) -> list[Group]:
    """Group the runs from the run index; no curve is read here (a group reads its runs'
    curves on first use, cut to its shortest run)."""
    c = res.columns
    runs: dict[tuple[Any, ...], list[int]] = {}
    for j, k in enumerate(res.run_names):
        det = res.run_detector.get(k) or ("none" if str(c["method"][j]) == "QL" else "macd")
        gk = (str(c["method"][j]), str(c["change_kind"][j]), int(c["change_start"][j]),
              int(c["change_duration"][j]), tuple((e, _fmt(c[e][j])) for e in res.extras), det)
        runs.setdefault(gk, []).append(j)
    groups = []
    for gk, members in runs.items():
        members = sorted(members, key=lambda j: int(c["seed"][j]))
        rk = [res.run_names[j] for j in members]
        lengths = [res.run_episodes[k] for k in rk]
        t = min(lengths)
        if notes is not None and any(n != t for n in lengths):
            notes.append(f"{gk[0]} {gk[5]} {gk[1]} start {gk[2]}: runs differ in length; "
                         f"cut to {t} episodes")
        groups.append(Group(gk[0], gk[1], gk[2], gk[3], gk[4], np.array([int(c["seed"][j]) for j in members]),
                            rk, detector=gk[5], hold=res.run_hold.get(rk[0], 500),
                            layout_path=res.run_layout.get(rk[0]), n_episodes=t, source=res))
    return sorted(groups, key=Group.sort_key)


def varying_conditions(groups: Sequence[Group]) -> list[str]:
    """Names of the condition entries (duration, swept keys) that differ between groups."""
    names = [n for n, _ in groups[0].condition] if groups else []
    return [n for i, n in enumerate(names) if len({g.condition[i][1] for g in groups}) > 1]


def condition_text(g: Group, varying: Sequence[str]) -> str:
    return ", ".join(f"{n}={v}" for n, v in g.condition if n in varying)


def parts(groups: Sequence[Group]) -> list[list[Group]]:
    """The groups split by swept values and layout, in group order: the *parts* ``dynrl
    plot`` draws one at a time."""
    out: dict[tuple[Any, ...], list[Group]] = {}
    for g in groups:
        out.setdefault((g.extras, str(g.layout_path or "")), []).append(g)
    return list(out.values())


def borrowed(part: Sequence[Group], groups: Sequence[Group]) -> list[Group]:
    """No-change groups of other parts a part's classification falls back on: for each
    (method, detector) of the part without no-change runs of its own, the first such."""
    have = {(g.method, g.detector) for g in part if not g.changes}
    out = []
    for md in sorted({(g.method, g.detector) for g in part} - have):
        h = next((x for x in groups if not x.changes and (x.method, x.detector) == md), None)
        if h is not None:
            out.append(h)
    return out

"""Grouping the runs of a results table into conditions (method, detector, change, swept values)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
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
    steps: np.ndarray
    """(R, T) steps per episode."""
    detections: np.ndarray
    """(R, T) detections per episode."""
    truncated: np.ndarray
    """(R, T) bool."""
    entropy: np.ndarray
    """(R, T) mean normalised policy entropy over the visited states."""
    detector: str = "macd"
    """The detector (``"none"`` for QL)."""
    hold: int = 500
    """``change.hold_episodes`` (retract)."""
    layout_path: Path | None = None
    """The runs' layout file when it is not the results' one (:attr:`Results.run_layout`)."""

    @property
    def end(self) -> int:
        """t_EE, the episode the change is complete: t_ES for the one-episode changes
        (abrupt, goal), else t_ES + duration (for retract: the end of the extension)."""
        return self.start if self.kind in ("abrupt", "goal") else self.start + self.duration

    @property
    def changes(self) -> bool:
        return self.kind != "none"

    @property
    def episodes(self) -> int:
        return int(self.steps.shape[1])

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
        return f"change at {self.start}" if self.kind == "extend" else f"{self.kind} change at {self.start}"

    def sort_key(self) -> tuple[Any, ...]:
        return (self.method, _order(DETECTORS, self.detector), self.extras, self.duration,
                not self.changes, _order(KINDS, self.kind), self.start)



def build_groups(res: Results, notes: list[str] | None = None) -> list[Group]:
    """Group the runs; each group's arrays are cut to its shortest run."""
    c = res.columns
    if res.run_codes is not None:
        codes, uk = res.run_codes, res.run_names
    else:  # columns built by hand
        uk_arr, codes = np.unique(c["run_key"].astype(str), return_inverse=True)
        uk = [str(k) for k in uk_arr]
    runs: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}
    order = np.argsort(codes, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(codes, minlength=len(uk)))]
    for i, _k in enumerate(uk):
        idx = order[bounds[i]:bounds[i + 1]]
        idx = idx[np.argsort(c["episode"][idx], kind="stable")]
        j = idx[0]
        det = res.run_detector.get(str(_k)) or ("none" if str(c["method"][j]) == "QL" else "macd")
        gk = (str(c["method"][j]), str(c["change_kind"][j]), int(c["change_start"][j]),
              int(c["change_duration"][j]), tuple((e, _fmt(c[e][j])) for e in res.extras), det)
        runs.setdefault(gk, {})[str(_k)] = idx
    groups = []
    for gk, members in runs.items():
        rk = sorted(members, key=lambda k: int(c["seed"][members[k][0]]))
        t = min(len(members[k]) for k in rk)
        if notes is not None and any(len(members[k]) != t for k in rk):
            notes.append(f"{gk[0]} {gk[5]} {gk[1]} start {gk[2]}: runs differ in length; "
                         f"cut to {t} episodes")

        def arr(name: str, dtype: Any, rk: list[str] = rk, t: int = t,
                members: dict[str, np.ndarray] = members) -> np.ndarray:
            return np.stack([np.asarray(c[name][members[k][:t]], dtype=dtype) for k in rk])

        groups.append(Group(gk[0], gk[1], gk[2], gk[3], gk[4],
                            np.array([int(c["seed"][members[k][0]]) for k in rk]), rk,
                            arr("steps", np.float64), arr("detections", np.float64),
                            arr("truncated", bool), arr("entropy", np.float64), gk[5],
                            res.run_hold.get(rk[0], 500), res.run_layout.get(rk[0])))
    return sorted(groups, key=Group.sort_key)


def varying_conditions(groups: Sequence[Group]) -> list[str]:
    """Names of the condition entries (duration, swept keys) that differ between groups."""
    names = [n for n, _ in groups[0].condition] if groups else []
    return [n for i, n in enumerate(names) if len({g.condition[i][1] for g in groups}) > 1]


def condition_text(g: Group, varying: Sequence[str]) -> str:
    return ", ".join(f"{n}={v}" for n, v in g.condition if n in varying)


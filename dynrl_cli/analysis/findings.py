"""The paper's five findings (SPEC section 5) as tests on a results table.

Each finding becomes a number computed from the runs and a verdict: ``holds``, ``partly``
or ``not``. The definitions (also in ``docs/fidelity.md``):

- *Influence* of a change starting at t_ES on a method: the mean over seeds of the
  excess steps per episode over the same method's no-change control with the same seed,
  in the window [t_ES, t_ES + window) (default 1000 episodes). Without a control in the
  table, the excess is taken over the method's mean steps in the 100 episodes before t_ES.
- F1 *the later the change, the larger its influence*: influence increases with t_ES, for
  QL and for PD (holds: strictly increasing for both; partly: for one).
- F2 *PD is less influenced than QL*: influence(PD) < influence(QL) at every t_ES
  (partly: at some).
- F3 *PD detects the change better the later it comes*: PD's detections per run in
  [t_ES, t_EE + 200) increase with t_ES (partly: the latest start has the most).
- F4 *few false detections*: PD's detections per 1000 episodes before t_ES (pooled over
  the starts) are below half its rate in the change window (partly: below the rate).
- F5 *without a change, PD's detections grow again late*: in PD's no-change control,
  detections per 1000 episodes in [3000, 5000) exceed those in [1500, 3000).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

FINDINGS = ("F1 later change, larger influence", "F2 PD less influenced than QL",
            "F3 PD detects better the later the change", "F4 few false detections",
            "F5 late rise of detections without change")


@dataclass
class Verdict:
    verdict: str  # holds | partly | not | n/a
    number: str

    def cell(self) -> str:
        return f"{self.verdict}: {self.number}"


def _increasing(v: list[float]) -> bool:
    return all(b > a for a, b in zip(v, v[1:], strict=False))


def influence(df: pd.DataFrame, method: str, start: int, window: int = 1000) -> float:
    """Mean excess steps per episode of ``method`` after a change at ``start`` (see module)."""
    ch = df[(df.method == method) & (df.change_kind != "none") & (df.change_start == start)]
    ctl = df[(df.method == method) & (df.change_kind == "none")]
    win = ch[(ch.episode >= start) & (ch.episode < start + window)]
    if win.empty:
        return float("nan")
    if not ctl.empty:
        c = ctl[(ctl.episode >= start) & (ctl.episode < start + window)]
        merged = win.merge(c[["seed", "episode", "steps"]], on=["seed", "episode"],
                           suffixes=("", "_ctl"))
        if not merged.empty:
            return float((merged.steps - merged.steps_ctl).mean())
    pre = ch[(ch.episode >= max(0, start - 100)) & (ch.episode < start)]
    base = float(pre.steps.mean()) if not pre.empty else float("nan")
    return float(win.steps.mean() - base)


def _rate(d: pd.DataFrame, lo: int, hi: int) -> float:
    w = d[(d.episode >= lo) & (d.episode < hi)]
    if w.empty:
        return float("nan")
    runs = w.seed.nunique() * w.change_start.nunique()
    episodes = runs * (hi - lo)
    return float(w.detections.sum() / max(1, episodes) * 1000)


def evaluate(df: pd.DataFrame, window: int = 1000) -> dict[str, Verdict]:
    """The five verdicts for one variant's table (columns: method, change_kind,
    change_start, change_duration, seed, episode, steps, detections)."""
    changed = df[df.change_kind != "none"]
    starts = sorted(int(s) for s in changed.change_start.unique())
    dur = int(changed.change_duration.iloc[0]) if not changed.empty else 175
    out: dict[str, Verdict] = {}
    inf = {m: [influence(df, m, s, window) for s in starts] for m in ("QL", "PD")}
    fmt = ", ".join
    if len(starts) >= 2 and all(np.isfinite(v).all() for v in inf.values()):
        inc = [_increasing(inf[m]) for m in ("QL", "PD")]
        out[FINDINGS[0]] = Verdict("holds" if all(inc) else "partly" if any(inc) else "not",
                                   "QL " + fmt(f"{v:.0f}" for v in inf["QL"]) + "; PD "
                                   + fmt(f"{v:.0f}" for v in inf["PD"]))
        less = [p < q for p, q in zip(inf["PD"], inf["QL"], strict=True)]
        out[FINDINGS[1]] = Verdict("holds" if all(less) else "partly" if any(less) else "not",
                                   "PD/QL " + fmt(f"{p / q:.2f}" if q else "-" for p, q in
                                                  zip(inf["PD"], inf["QL"], strict=True)))
    else:
        out[FINDINGS[0]] = out[FINDINGS[1]] = Verdict("n/a", "needs QL and PD at >= 2 starts")
    pd_ch = changed[changed.method == "PD"]
    if len(starts) >= 2 and not pd_ch.empty:
        det = []
        for s in starts:
            w = pd_ch[(pd_ch.change_start == s) & (pd_ch.episode >= s) & (pd_ch.episode < s + dur + 200)]
            det.append(float(w.detections.sum() / max(1, w.seed.nunique())))
        v = "holds" if _increasing(det) else "partly" if det[-1] == max(det) else "not"
        out[FINDINGS[2]] = Verdict(v, "per run " + fmt(f"{d:.1f}" for d in det))
        before = pd_ch[pd_ch.episode < pd_ch.change_start]
        n_before = sum(int(s) * pd_ch[pd_ch.change_start == s].seed.nunique() for s in starts)
        r_before = float(before.detections.sum() / max(1, n_before) * 1000)
        inwin = pd_ch[(pd_ch.episode >= pd_ch.change_start)
                      & (pd_ch.episode < pd_ch.change_start + dur + 200)]
        n_win = sum((dur + 200) * pd_ch[pd_ch.change_start == s].seed.nunique() for s in starts)
        r_win = float(inwin.detections.sum() / max(1, n_win) * 1000)
        v = "holds" if r_before < 0.5 * r_win else "partly" if r_before < r_win else "not"
        out[FINDINGS[3]] = Verdict(v, f"{r_before:.2f} vs {r_win:.2f} per 1000 episodes")
    else:
        out[FINDINGS[2]] = out[FINDINGS[3]] = Verdict("n/a", "needs PD at >= 2 starts")
    ctl = df[(df.method == "PD") & (df.change_kind == "none")]
    if not ctl.empty and int(ctl.episode.max()) >= 4999:
        a, b = _rate(ctl, 1500, 3000), _rate(ctl, 3000, 5000)
        out[FINDINGS[4]] = Verdict("holds" if b > a else "not",
                                   f"{a:.2f} -> {b:.2f} per 1000 episodes")
    else:
        out[FINDINGS[4]] = Verdict("n/a", "needs PD without change over 5000 episodes")
    return out


def findings_matrix(df: pd.DataFrame, by: str | None = None, window: int = 1000
                    ) -> pd.DataFrame:
    """Rows = variants (values of column ``by``, or one row), columns = the findings."""
    groups: list[tuple[Any, pd.DataFrame]] = list(df.groupby(by)) if by else [("all", df)]
    rows = []
    for name, d in groups:
        verdicts = evaluate(d, window)
        rows.append({"variant": name, **{k: v.cell() for k, v in verdicts.items()},
                     "holds": sum(v.verdict == "holds" for v in verdicts.values())})
    return pd.DataFrame(rows)

"""The paper's five findings (SPEC section 5) as tests on a results table.

Each finding becomes a number computed from the runs and a verdict: ``holds``, ``partly``
or ``not``. The definitions (also in ``docs/fidelity.md``):

- *Influence* of a change starting at t_ES on a method, per seed: the excess steps per
  episode over the same method's no-change control with the same seed, in the window
  [t_ES, t_ES + window) (default 1000 episodes). Without a control in the table, the
  excess is taken over the run's mean steps in the 100 episodes before t_ES.
- A comparison of two quantities counts as *shown* when the mean difference over seeds
  exceeds twice its standard error in the expected direction (paired by seed where the
  same seeds exist on both sides), *against* when it does so in the other direction, and
  *unclear* otherwise. A finding *holds* when all its comparisons are shown, is *partly*
  there when some are shown and none is against, and does *not* hold otherwise.
- F1 *the later the change, the larger its influence*: influence(t1) < influence(t2) for
  each pair of consecutive starts, for QL and for PD.
- F2 *PD is less influenced than QL*: influence(PD) < influence(QL) at every start.
- F3 *PD detects the change better the later it comes*: PD's detections per run in
  [t_ES, t_EE + 200) increase from each start to the next.
- F4 *few false detections*: PD's detection rate before t_ES (per 1000 episodes, over
  the starts) is below half its rate in the change window.
- F5 *without a change, PD's detections grow again late*: in PD's no-change control,
  the detection rate in [3000, 5000) exceeds that in [1500, 3000).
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


def _compare(lo: np.ndarray, hi: np.ndarray, paired: bool) -> int:
    """+1 when ``hi`` exceeds ``lo`` by more than 2 standard errors, -1 for the reverse,
    0 when unclear. Arrays hold one value per seed."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if paired and len(lo) == len(hi) and len(lo) > 1:
        d = hi - lo
        se = d.std(ddof=1) / np.sqrt(len(d))
        m = d.mean()
    elif len(lo) > 1 and len(hi) > 1:
        m = hi.mean() - lo.mean()
        se = np.sqrt(lo.var(ddof=1) / len(lo) + hi.var(ddof=1) / len(hi))
    else:
        return 0
    if se == 0:
        return int(np.sign(m))
    return 1 if m > 2 * se else -1 if m < -2 * se else 0


def _verdict(signs: list[int]) -> str:
    if signs and all(x == 1 for x in signs):
        return "holds"
    if any(x == 1 for x in signs) and not any(x == -1 for x in signs):
        return "partly"
    return "not"


def influence_per_seed(df: pd.DataFrame, method: str, start: int, window: int = 1000
                       ) -> pd.Series:
    """Excess steps per episode of ``method`` after a change at ``start``, one per seed."""
    ch = df[(df.method == method) & (df.change_kind != "none") & (df.change_start == start)]
    win = ch[(ch.episode >= start) & (ch.episode < start + window)]
    if win.empty:
        return pd.Series(dtype=float)
    ctl = df[(df.method == method) & (df.change_kind == "none")]
    if not ctl.empty:
        c = ctl[(ctl.episode >= start) & (ctl.episode < start + window)]
        merged = win.merge(c[["seed", "episode", "steps"]], on=["seed", "episode"],
                           suffixes=("", "_ctl"))
        if not merged.empty:
            return (merged.steps - merged.steps_ctl).groupby(merged.seed).mean()
    pre = ch[(ch.episode >= max(0, start - 100)) & (ch.episode < start)]
    base = pre.groupby("seed").steps.mean()
    return win.groupby("seed").steps.mean() - base.reindex(win.seed.unique()).fillna(0.0)


def influence(df: pd.DataFrame, method: str, start: int, window: int = 1000) -> float:
    """Mean over seeds of :func:`influence_per_seed`."""
    v = influence_per_seed(df, method, start, window)
    return float(v.mean()) if len(v) else float("nan")


def _rate_per_seed(d: pd.DataFrame) -> pd.Series:
    """Detections per 1000 episodes of the rows of ``d``, per seed."""
    g = d.groupby("seed")
    return g.detections.sum() / g.size().clip(lower=1) * 1000


def evaluate(df: pd.DataFrame, window: int = 1000) -> dict[str, Verdict]:
    """The five verdicts for one variant's table (columns: method, change_kind,
    change_start, change_duration, seed, episode, steps, detections)."""
    changed = df[df.change_kind != "none"]
    starts = sorted(int(s) for s in changed.change_start.unique())
    dur = int(changed.change_duration.iloc[0]) if not changed.empty else 175
    out: dict[str, Verdict] = {}
    fmt = ", ".join
    methods = set(changed.method)
    if len(starts) >= 2 and {"QL", "PD"} <= methods:
        inf = {m: [influence_per_seed(df, m, s, window) for s in starts] for m in ("QL", "PD")}
        means = {m: [float(v.mean()) for v in inf[m]] for m in inf}
        signs = [_compare(a.to_numpy(), b.to_numpy(), paired=False)
                 for m in ("QL", "PD") for a, b in zip(inf[m], inf[m][1:], strict=False)]
        out[FINDINGS[0]] = Verdict(_verdict(signs), "QL " + fmt(f"{v:.0f}" for v in means["QL"])
                                   + "; PD " + fmt(f"{v:.0f}" for v in means["PD"]))
        signs2 = []
        for q, p in zip(inf["QL"], inf["PD"], strict=True):
            common = q.index.intersection(p.index)
            signs2.append(_compare(p.loc[common].to_numpy(), q.loc[common].to_numpy(), paired=True))
        ratios = fmt(f"{p / q:.2f}" if q else "-" for p, q in zip(means["PD"], means["QL"], strict=True))
        out[FINDINGS[1]] = Verdict(_verdict(signs2), f"PD/QL {ratios}")
    else:
        out[FINDINGS[0]] = out[FINDINGS[1]] = Verdict("n/a", "needs QL and PD at >= 2 starts")
    pd_ch = changed[changed.method == "PD"]
    if len(starts) >= 2 and not pd_ch.empty:
        det = []
        for s in starts:
            g = pd_ch[pd_ch.change_start == s]
            w = g[(g.episode >= s) & (g.episode < s + dur + 200)]
            det.append(w.groupby("seed").detections.sum().reindex(g.seed.unique(), fill_value=0))
        signs3 = [_compare(a.to_numpy(), b.to_numpy(), paired=False)
                  for a, b in zip(det, det[1:], strict=False)]
        out[FINDINGS[2]] = Verdict(_verdict(signs3),
                                   "per run " + fmt(f"{float(d.mean()):.1f}" for d in det))
        r_before = _rate_per_seed(pd_ch[pd_ch.episode < pd_ch.change_start])
        r_win = _rate_per_seed(pd_ch[(pd_ch.episode >= pd_ch.change_start)
                                     & (pd_ch.episode < pd_ch.change_start + dur + 200)])
        common = r_before.index.intersection(r_win.index)
        sign4 = _compare(r_before.loc[common].to_numpy(), 0.5 * r_win.loc[common].to_numpy(),
                         paired=True)
        out[FINDINGS[3]] = Verdict(_verdict([sign4]), f"{float(r_before.mean()):.2f} vs "
                                   f"{float(r_win.mean()):.2f} per 1000 episodes")
    else:
        out[FINDINGS[2]] = out[FINDINGS[3]] = Verdict("n/a", "needs PD at >= 2 starts")
    ctl = df[(df.method == "PD") & (df.change_kind == "none")]
    if not ctl.empty and int(ctl.episode.max()) >= 4999:
        a = _rate_per_seed(ctl[(ctl.episode >= 1500) & (ctl.episode < 3000)])
        b = _rate_per_seed(ctl[(ctl.episode >= 3000) & (ctl.episode < 5000)])
        out[FINDINGS[4]] = Verdict(_verdict([_compare(a.to_numpy(), b.to_numpy(), paired=True)]),
                                   f"{float(a.mean()):.2f} -> {float(b.mean()):.2f} per 1000 episodes")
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

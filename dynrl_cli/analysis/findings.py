"""The paper's five findings (its section 5) as tests on a results table.

Each finding becomes a number computed from the runs and a verdict: ``holds``, ``partly``
or ``not``. The definitions (also in ``docs/fidelity.md``):

- *Influence* of a change starting at t_ES on a method, per seed: the excess steps per
  episode over the same method's no-change control with the same seed, in the window
  [t_ES, t_ES + window) (default 1000 episodes). Without a control in the table, the
  excess is taken over the run's mean steps in the 100 episodes before t_ES.
- A comparison of two quantities is a test on the seeds: where both sides have the same
  seeds (the design shares them across methods and change starts) a two-sided paired
  t-test on the per-seed differences, else Welch's t-test. It counts as *shown* when
  p < alpha (0.05) and the mean difference is in the expected direction, *against* when
  p < alpha the other way, *unclear* otherwise. The matrix says how many comparisons it
  makes; with ``holm=True`` the p-values are Holm-adjusted over all of them. A finding
  *holds* when all its comparisons are shown, is *partly* there when some are shown and
  none is against, and does *not* hold otherwise.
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

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from dynrl_cli.analysis.stats import Paired, holm, paired_t, verdict, welch_t

FINDINGS = ("F1 later change, larger influence", "F2 PD less influenced than QL",
            "F3 PD detects better the later the change", "F4 few false detections",
            "F5 late rise of detections without change")


ALPHA = 0.05


@dataclass
class Comparison:
    """One tested comparison of a finding: ``hi - lo`` is expected to be positive."""

    test: Paired
    what: str

    def sign(self, alpha: float = ALPHA, p: float | None = None) -> int:
        return verdict(self.test, alpha, p)


@dataclass
class Verdict:
    verdict: str  # holds | partly | not | n/a
    number: str
    comparisons: list[Comparison] = field(default_factory=list)

    def cell(self) -> str:
        return f"{self.verdict}: {self.number}"


def compare(lo: np.ndarray | pd.Series, hi: np.ndarray | pd.Series, paired: bool = True) -> Paired:
    """``hi - lo`` tested: paired by seed (Series indexed by seed: on the common seeds;
    arrays: row by row) when ``paired``, else Welch's t-test."""
    if isinstance(lo, pd.Series) and isinstance(hi, pd.Series):
        common = lo.index.intersection(hi.index)
        if paired and len(common) >= 2:
            return paired_t(hi.loc[common].to_numpy(float) - lo.loc[common].to_numpy(float))
        return welch_t(lo.to_numpy(float), hi.to_numpy(float))
    a, b = np.asarray(lo, float), np.asarray(hi, float)
    if paired and a.shape == b.shape and a.size >= 2:
        return paired_t(b - a)
    return welch_t(a, b)


def _compare(lo: np.ndarray, hi: np.ndarray, paired: bool) -> int:
    """+1 when ``hi`` exceeds ``lo`` significantly (p < 0.05), -1 for the reverse, 0 unclear."""
    return verdict(compare(lo, hi, paired))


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


def _fmt_paired(x: Paired) -> str:
    return f"{x.diff:+.1f} [{x.lo:+.1f}, {x.hi:+.1f}]"


def _judge(comps: list[Comparison], alpha: float, padj: dict[int, float] | None) -> str:
    return _verdict([c.sign(alpha, None if padj is None else padj.get(id(c))) for c in comps])


def evaluate(df: pd.DataFrame, window: int = 1000, *, alpha: float = ALPHA,
             padj: dict[int, float] | None = None) -> dict[str, Verdict]:
    """The five verdicts for one variant's table (columns: method, change_kind,
    change_start, change_duration, seed, episode, steps, detections).

    Args:
        padj: adjusted p-values by ``id`` of a comparison (see :func:`findings_matrix`);
            the comparisons' own p-values when None.
    """
    changed = df[df.change_kind != "none"]
    starts = sorted(int(s) for s in changed.change_start.unique())
    dur = int(changed.change_duration.iloc[0]) if not changed.empty else 175
    out: dict[str, Verdict] = {}
    fmt = ", ".join
    methods = set(changed.method)
    if len(starts) >= 2 and {"QL", "PD"} <= methods:
        inf = {m: [influence_per_seed(df, m, s, window) for s in starts] for m in ("QL", "PD")}
        means = {m: [float(v.mean()) for v in inf[m]] for m in inf}
        c1 = [Comparison(compare(a, b), f"{m} influence {s0} -> {s1}")
              for m in ("QL", "PD") for a, b, s0, s1 in zip(inf[m], inf[m][1:], starts, starts[1:], strict=False)]
        out[FINDINGS[0]] = Verdict("", "QL " + fmt(f"{v:.0f}" for v in means["QL"])
                                   + "; PD " + fmt(f"{v:.0f}" for v in means["PD"]), c1)
        # PD less influenced: QL - PD > 0, paired by seed
        c2 = [Comparison(compare(p, q), f"QL - PD influence at {s}")
              for q, p, s in zip(inf["QL"], inf["PD"], starts, strict=True)]
        diffs = fmt(f"{s}: {_fmt_paired(paired_t((p - q).dropna().to_numpy()))}"
                    for q, p, s in zip(inf["QL"], inf["PD"], starts, strict=True))
        out[FINDINGS[1]] = Verdict("", f"PD-QL per seed {diffs}", c2)
    else:
        out[FINDINGS[0]] = out[FINDINGS[1]] = Verdict("n/a", "needs QL and PD at >= 2 starts")
    pd_ch = changed[changed.method == "PD"]
    if len(starts) >= 2 and not pd_ch.empty:
        det = []
        for s in starts:
            g = pd_ch[pd_ch.change_start == s]
            w = g[(g.episode >= s) & (g.episode < s + dur + 200)]
            det.append(w.groupby("seed").detections.sum().reindex(g.seed.unique(), fill_value=0))
        c3 = [Comparison(compare(a, b), f"PD detections {s0} -> {s1}")
              for a, b, s0, s1 in zip(det, det[1:], starts, starts[1:], strict=False)]
        out[FINDINGS[2]] = Verdict("", "per run " + fmt(f"{float(d.mean()):.1f}" for d in det), c3)
        r_before = _rate_per_seed(pd_ch[pd_ch.episode < pd_ch.change_start])
        r_win = _rate_per_seed(pd_ch[(pd_ch.episode >= pd_ch.change_start)
                                     & (pd_ch.episode < pd_ch.change_start + dur + 200)])
        c4 = [Comparison(compare(r_before, 0.5 * r_win), "PD rate before < half the window's")]
        out[FINDINGS[3]] = Verdict("", f"{float(r_before.mean()):.2f} vs "
                                   f"{float(r_win.mean()):.2f} per 1000 episodes", c4)
    else:
        out[FINDINGS[2]] = out[FINDINGS[3]] = Verdict("n/a", "needs PD at >= 2 starts")
    ctl = df[(df.method == "PD") & (df.change_kind == "none")]
    if not ctl.empty and int(ctl.episode.max()) >= 4999:
        a = _rate_per_seed(ctl[(ctl.episode >= 1500) & (ctl.episode < 3000)])
        b = _rate_per_seed(ctl[(ctl.episode >= 3000) & (ctl.episode < 5000)])
        out[FINDINGS[4]] = Verdict("", f"{float(a.mean()):.2f} -> {float(b.mean()):.2f} per 1000 episodes",
                                   [Comparison(compare(a, b), "PD no-change rate [1500,3000) -> [3000,5000)")])
    else:
        out[FINDINGS[4]] = Verdict("n/a", "needs PD without change over 5000 episodes")
    for v in out.values():
        if v.verdict != "n/a":
            v.verdict = _judge(v.comparisons, alpha, padj)
    return out


def pd_minus_ql(df: pd.DataFrame, window: int = 1000, level: float = 0.95) -> pd.DataFrame:
    """Per change start: PD's influence minus QL's, paired by seed (mean, t interval, p)."""
    changed = df[df.change_kind != "none"]
    rows = []
    for s in sorted(int(x) for x in changed.change_start.unique()):
        q, p = influence_per_seed(df, "QL", s, window), influence_per_seed(df, "PD", s, window)
        common = q.index.intersection(p.index)
        if not len(common):
            continue
        x = paired_t(p.loc[common].to_numpy(float) - q.loc[common].to_numpy(float), level)
        rows.append({"change_start": s, "pairs": x.pairs, "pd_minus_ql": x.diff, "lo": x.lo, "hi": x.hi,
                     "p": x.p})
    return pd.DataFrame(rows)


def findings_matrix(df: pd.DataFrame, by: str | None = None, window: int = 1000, *,
                    alpha: float = ALPHA, holm_adjust: bool = False) -> pd.DataFrame:
    """Rows = variants (values of column ``by``, or one row), columns = the findings, the
    number of comparisons behind each row (``comparisons``) and the number in the whole
    matrix (``comparisons_total``, the family of the Holm adjustment when ``holm_adjust``)."""
    groups: list[tuple[Any, pd.DataFrame]] = list(df.groupby(by)) if by else [("all", df)]
    first = [(name, d, evaluate(d, window, alpha=alpha)) for name, d in groups]
    comps = [c for _, _, v in first for f in v.values() for c in f.comparisons]
    padj = None
    if holm_adjust and comps:
        padj = {id(c): float(a) for c, a in zip(comps, holm([c.test.p for c in comps]), strict=True)}
    rows = []
    for name, _d, verdicts in first:
        if padj is not None:
            for v in verdicts.values():
                if v.verdict != "n/a":
                    v.verdict = _judge(v.comparisons, alpha, padj)
        rows.append({"variant": name, **{k: v.cell() for k, v in verdicts.items()},
                     "holds": sum(v.verdict == "holds" for v in verdicts.values()),
                     "comparisons": sum(len(v.comparisons) for v in verdicts.values()),
                     "comparisons_total": len(comps),
                     "criterion": f"paired t, p < {alpha:g}" + (", Holm over the matrix" if padj else "")})
    return pd.DataFrame(rows)

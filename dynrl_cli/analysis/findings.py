"""The paper's five findings (its section 5) as tests on a results table.

Each finding becomes a number computed from the runs and a verdict: ``holds``, ``partly``
or ``not``. The definitions (also in ``docs/fidelity.md``):

- *Influence* of a change starting at t_ES on a method, per seed: the excess steps per
  episode over the same method's no-change control with the same seed, in the window
  [t_ES, t_ES + window) (default 1000 episodes). Without a control in the table, the
  excess is taken over QL's mean steps in the 100 episodes before t_ES, same seed (the
  run's own where the table has no QL run of that seed): one reference for both methods,
  so a method whose level before the change is worse does not look less influenced.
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

Everything is computed from per-run window sums (:mod:`dynrl_cli.analysis.findings_runs`):
``dynrl findings`` reads a folder variant by variant and never holds its table; a pandas
table (the functions' earlier input) is reduced to the same sums first.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.analysis.findings_runs import LATE, Run, as_windows, read_runs, runs_from_frame, window_name
from dynrl_cli.analysis.stats import Paired, holm, paired_t, verdict, welch_t

FINDINGS = ("F1 later change, larger influence", "F2 PD less influenced than QL",
            "F3 PD detects better the later the change", "F4 few false detections",
            "F5 late rise of detections without change")


ALPHA = 0.05

#: Per-seed values, in the order their seeds were met.
PerSeed = dict[int, float]


@dataclass
class Comparison:
    """One tested comparison of a finding: ``hi - lo`` is expected to be positive."""

    test: Paired
    what: str
    base: float = float("nan")
    """The mean of the side expected lower (for an effect relative to it)."""

    def sign(self, alpha: float = ALPHA, p: float | None = None) -> int:
        return verdict(self.test, alpha, p)


@dataclass
class Verdict:
    verdict: str  # holds | partly | not | n/a
    number: str
    comparisons: list[Comparison] = field(default_factory=list)

    def cell(self) -> str:
        return f"{self.verdict}: {self.number}"


def compare(lo: np.ndarray | PerSeed | Any, hi: np.ndarray | PerSeed | Any, paired: bool = True) -> Paired:
    """``hi - lo`` tested: paired by seed (per-seed values: on the common seeds; arrays:
    row by row) when ``paired``, else Welch's t-test."""
    if hasattr(lo, "to_dict") and hasattr(hi, "to_dict"):  # pandas Series indexed by seed
        lo, hi = lo.to_dict(), hi.to_dict()
    if isinstance(lo, dict) and isinstance(hi, dict):
        common = [k for k in lo if k in hi]
        if paired and len(common) >= 2:
            return paired_t(np.array([hi[k] for k in common], float) - np.array([lo[k] for k in common], float))
        return welch_t(np.array(list(lo.values()), float), np.array(list(hi.values()), float))
    a, b = np.asarray(lo, float), np.asarray(hi, float)
    if paired and a.shape == b.shape and a.size >= 2:
        return paired_t(b - a)
    return welch_t(a, b)


def _compare(lo: np.ndarray, hi: np.ndarray, paired: bool) -> int:
    """+1 when ``hi`` exceeds ``lo`` significantly (p < 0.05), -1 for the reverse, 0 unclear."""
    return verdict(compare(lo, hi, paired))


def _verdict(signs: list[int]) -> str:
    """``holds`` (all shown), ``partly`` (some shown, none against), ``contradicted``
    (some significantly the other way, none shown), else ``not``."""
    if signs and all(x == 1 for x in signs):
        return "holds"
    if any(x == 1 for x in signs) and not any(x == -1 for x in signs):
        return "partly"
    if any(x == -1 for x in signs) and not any(x == 1 for x in signs):
        return "contradicted"
    return "not"


def _runs(data: Any, window: int | Sequence[int]) -> list[Run]:
    """The runs of a pandas table (reduced for ``window``), or ``data`` itself."""
    if isinstance(data, list):
        return data
    return next(runs_from_frame(data, window))[1]


def _add(acc: dict[int, list[float]], seed: int, total: float, n: int) -> None:
    a = acc.setdefault(seed, [0.0, 0])
    a[0] += total
    a[1] += n


def _seeds_in_order(acc: dict[int, list[float]]) -> list[int]:
    return sorted(k for k, (_, n) in acc.items() if n > 0)


def influence_runs(runs: Sequence[Run], method: str, start: int, window: int = 1000) -> PerSeed:
    """Excess steps per episode of ``method`` after a change at ``start``, one per seed
    (sorted), over one reference common to every method: **QL's** no-change run of the
    same seed where the table has one (so PD - QL is the raw difference of their steps
    after the change, whatever PD's false alarms cost it without a change), else the mean
    of QL's 100 episodes before the change, same seed (the run's own where no QL run of
    that seed is in ``runs``). A method is never measured against its own control."""
    ch = [r for r in runs if r.method == method and r.changes and r.start == start]
    win: dict[int, list[float]] = {}
    for r in ch:
        _add(win, r.seed, *r.sum("steps", start, start + window))
    if not _seeds_in_order(win):
        return {}
    ctl = [r for r in runs if r.method == "QL" and not r.changes]
    if ctl:
        acc: dict[int, list[float]] = {}
        for a in ch:
            for b in ctl:
                if a.seed == b.seed:
                    hi = min(start + window, a.episodes, b.episodes)
                    sa, na = a.sum("steps", start, hi)
                    sb, _ = b.sum("steps", start, hi)
                    _add(acc, a.seed, sa - sb, na)
        if _seeds_in_order(acc):
            return {k: acc[k][0] / acc[k][1] for k in _seeds_in_order(acc)}
    pre: dict[int, list[float]] = {}
    ql = [r for r in runs if r.method == "QL" and r.changes and r.start == start]
    for r in ch:
        ref = [q for q in ql if q.seed == r.seed] or [r]
        for q in ref:
            _add(pre, r.seed, *q.sum("steps", max(0, start - 100), start))
    return {k: win[k][0] / win[k][1] - (pre[k][0] / pre[k][1] if k in pre and pre[k][1] else 0.0)
            for k in _seeds_in_order(win)}


def influence_per_seed(df: Any, method: str, start: int, window: int = 1000) -> PerSeed:
    """:func:`influence_runs` of a pandas table."""
    return influence_runs(_runs(df, window), method, start, window)


def _mean(v: PerSeed) -> float:
    return float(np.mean(list(v.values()))) if v else float("nan")


def influence(df: Any, method: str, start: int, window: int = 1000) -> float:
    """Mean over seeds of :func:`influence_per_seed`."""
    return _mean(influence_per_seed(df, method, start, window))


def _rates(runs: Iterable[Run], window: Any) -> PerSeed:
    """Detections per 1000 episodes per seed over the rows of the window ``window(run)``."""
    acc: dict[int, list[float]] = {}
    for r in runs:
        lo, hi = window(r)
        _add(acc, r.seed, *r.sum("detections", lo, hi))
    return {k: acc[k][0] / max(acc[k][1], 1) * 1000 for k in _seeds_in_order(acc)}


def _fmt_paired(x: Paired) -> str:
    return f"{x.diff:+.1f} [{x.lo:+.1f}, {x.hi:+.1f}]"


def _judge(comps: list[Comparison], alpha: float, padj: dict[int, float] | None) -> str:
    return _verdict([c.sign(alpha, None if padj is None else padj.get(id(c))) for c in comps])


def evaluate(data: Any, window: int = 1000, *, alpha: float = ALPHA,
             padj: dict[int, float] | None = None) -> dict[str, Verdict]:
    """The five verdicts for one variant: its runs (:mod:`.findings_runs`), or its pandas
    table (columns: method, change_kind, change_start, change_duration, seed, episode,
    steps, detections).

    Args:
        padj: adjusted p-values by ``id`` of a comparison (see :func:`findings_matrix`);
            the comparisons' own p-values when None.
    """
    runs = _runs(data, window)
    window = as_windows(window)[0]
    changed = [r for r in runs if r.changes]
    starts = sorted({r.start for r in changed})
    dur = changed[0].duration if changed else 175
    out: dict[str, Verdict] = {}
    fmt = ", ".join
    me = treated(runs)
    methods = {r.method for r in changed}
    if len(starts) >= 2 and {"QL", me} <= methods:
        inf = {m: [influence_runs(runs, m, s, window) for s in starts] for m in ("QL", me)}
        means = {m: [_mean(v) for v in inf[m]] for m in inf}
        c1 = [Comparison(compare(a, b), f"{m} influence {s0} -> {s1}", _mean(a))
              for m in ("QL", me) for a, b, s0, s1 in zip(inf[m], inf[m][1:], starts, starts[1:], strict=False)]
        out[FINDINGS[0]] = Verdict("", "QL " + fmt(f"{v:.0f}" for v in means["QL"])
                                   + f"; {me} " + fmt(f"{v:.0f}" for v in means[me]), c1)
        # less influenced than QL: QL - it > 0, paired by seed
        c2 = [Comparison(compare(p, q), f"QL - {me} influence at {s}", _mean(p))
              for q, p, s in zip(inf["QL"], inf[me], starts, strict=True)]
        diffs = fmt(f"{s}: {_fmt_paired(paired_t(np.array([p[k] - q[k] for k in sorted(set(p) & set(q))])))}"
                    for q, p, s in zip(inf["QL"], inf[me], starts, strict=True))
        out[FINDINGS[1]] = Verdict("", f"{me}-QL per seed {diffs}", c2)
    else:
        out[FINDINGS[0]] = out[FINDINGS[1]] = Verdict("n/a", f"needs QL and {me} at >= 2 starts")
    pd_ch = [r for r in changed if r.method == "PD"]
    if len(starts) >= 2 and pd_ch:
        det: list[PerSeed] = []
        for s in starts:
            mine = [r for r in pd_ch if r.start == s]
            d: PerSeed = {}
            for r in mine:
                d[r.seed] = d.get(r.seed, 0.0) + r.sum("detections", s, s + dur + 200)[0]
            det.append(d)
        c3 = [Comparison(compare(a, b), f"PD detections {s0} -> {s1}")
              for a, b, s0, s1 in zip(det, det[1:], starts, starts[1:], strict=False)]
        out[FINDINGS[2]] = Verdict("", "per run " + fmt(f"{_mean(d):.1f}" for d in det), c3)
        # the latest start only: before the earlier ones the detector has hardly warmed up
        # (nothing fires in the first few hundred episodes), which would dilute the rate
        late = [r for r in pd_ch if r.start == starts[-1]]
        r_before = _rates(late, lambda r: (0, r.start))
        r_win = _rates(late, lambda r: (r.start, r.start + dur + 200))
        c4 = [Comparison(compare(r_before, {k: 0.5 * v for k, v in r_win.items()}),
                         "PD rate before < half the window's")]
        out[FINDINGS[3]] = Verdict("", f"{_mean(r_before):.2f} vs {_mean(r_win):.2f} per 1000 episodes "
                                       f"(start {starts[-1]})", c4)
    else:
        out[FINDINGS[2]] = out[FINDINGS[3]] = Verdict("n/a", "needs PD at >= 2 starts")
    ctl = [r for r in runs if r.method == "PD" and not r.changes]
    if ctl and max(r.last for r in ctl) >= 4999:
        a = _rates(ctl, lambda r: LATE[0])
        b = _rates(ctl, lambda r: LATE[1])
        out[FINDINGS[4]] = Verdict("", f"{_mean(a):.2f} -> {_mean(b):.2f} per 1000 episodes",
                                   [Comparison(compare(a, b), "PD no-change rate [1500,3000) -> [3000,5000)")])
    else:
        out[FINDINGS[4]] = Verdict("n/a", "needs PD without change over 5000 episodes")
    for v in out.values():
        if v.verdict != "n/a":
            v.verdict = _judge(v.comparisons, alpha, padj)
    return out


def treated(runs: Sequence[Run]) -> str:
    """The method a variant compares with QL: PD when it has PD runs, else its one other
    method (Dyna-Q, for example), else PD."""
    others = sorted({r.method for r in runs} - {"QL"})
    return "PD" if "PD" in others or len(others) != 1 else others[0]


def pd_minus_ql_rows(runs: Sequence[Run], window: int = 1000, level: float = 0.95) -> list[dict[str, Any]]:
    """Per change start: the :func:`treated` method's influence (PD's) minus QL's, paired
    by seed (mean, t interval, p)."""
    rows = []
    me = treated(runs)
    for s in sorted({r.start for r in runs if r.changes}):
        q, p = influence_runs(runs, "QL", s, window), influence_runs(runs, me, s, window)
        common = [k for k in q if k in p]
        if not common:
            continue
        x = paired_t(np.array([p[k] for k in common], float) - np.array([q[k] for k in common], float), level)
        rows.append({"change_start": s, "method": me, "pairs": x.pairs, "pd_minus_ql": x.diff, "lo": x.lo,
                     "hi": x.hi, "p": x.p})
    return rows


def pd_minus_ql(df: Any, window: int = 1000, level: float = 0.95) -> Any:
    """:func:`pd_minus_ql_rows` of a pandas table, as a DataFrame."""
    import pandas as pd

    return pd.DataFrame(pd_minus_ql_rows(_runs(df, window), window, level))


#: The findings whose numbers depend on the influence window.
WINDOWED = FINDINGS[:2]


def _window_family(variants_list: list[tuple[Any, list[Run]]], window: int, alpha: float,
                   holm_adjust: bool) -> tuple[list[tuple[Any, dict[str, Verdict]]], dict[int, float] | None, int]:
    """The verdicts of every variant at one influence window, with the Holm-adjusted
    p-values over all the comparisons of the matrix at that window (when asked)."""
    first = [(name, evaluate(runs, window, alpha=alpha)) for name, runs in variants_list]
    comps = [c for _, v in first for f in v.values() for c in f.comparisons]
    padj = None
    if holm_adjust and comps:
        padj = {id(c): float(a) for c, a in zip(comps, holm([c.test.p for c in comps]), strict=True)}
        for _, verdicts in first:
            for v in verdicts.values():
                if v.verdict != "n/a":
                    v.verdict = _judge(v.comparisons, alpha, padj)
    return first, padj, len(comps)


def matrix_rows(variants: Iterable[tuple[Any, list[Run]]], window: int = 1000, *, alpha: float = ALPHA,
                holm_adjust: bool = False, windows: Sequence[int] = (),
                windowed: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """The rows of :func:`findings_matrix` from (variant, runs) pairs.

    Args:
        window: the influence window the verdicts rest on (stated before looking).
        windows: other influence windows findings 1 and 2 are also judged over (the runs
            must have been reduced for them, :func:`read_runs`); a verdict that differs
            at one of them is named in the cell.
        windowed: collects one row per (variant, window, comparison) of findings 1 and 2.
    """
    variants_list = list(variants)
    first, padj, total = _window_family(variants_list, window, alpha, holm_adjust)
    others = {w: _window_family(variants_list, w, alpha, holm_adjust) for w in windows if w != window}
    rows = []
    ref = {name: next((r.borrowed_from for r in runs if r.borrowed_from), "") for name, runs in variants_list}
    for i, (name, verdicts) in enumerate(first):
        cells = {k: v.cell() for k, v in verdicts.items()}
        for f in WINDOWED:
            if verdicts[f].verdict == "n/a" or not others:
                continue
            diff = [f"{window_name(w)}: {fam[0][i][1][f].verdict}" for w, fam in others.items()
                    if fam[0][i][1][f].verdict != verdicts[f].verdict]
            cells[f] += (f" [window {window_name(window)}; " + (", ".join(diff) if diff else "the same at "
                         + ", ".join(window_name(w) for w in others)) + "]")
        rows.append({"variant": name, **cells,
                     "holds": sum(v.verdict == "holds" for v in verdicts.values()),
                     "comparisons": sum(len(v.comparisons) for v in verdicts.values()),
                     "comparisons_total": total,
                     "window": window_name(window),
                     "ql_from": ref[name],
                     "criterion": f"paired t, p < {alpha:g}" + (", Holm over the matrix" if padj else "")})
    if windowed is not None:
        fams = {window: (first, padj, total), **others}
        for w in sorted(fams):
            fam, adj, _ = fams[w]
            for name, verdicts in fam:
                for f in WINDOWED:
                    for c in verdicts[f].comparisons:
                        t = c.test
                        windowed.append({
                            "variant": name, "window": window_name(w), "finding": f.split()[0],
                            "comparison": c.what, "expected": "positive", "diff": t.diff, "lo": t.lo, "hi": t.hi,
                            "relative": t.diff / c.base if c.base and np.isfinite(c.base) else float("nan"),
                            "pairs": t.pairs, "p": t.p, "p_holm": adj.get(id(c), float("nan")) if adj else float("nan"),
                            "verdict": verdicts[f].verdict, "rests_on": w == window})
    return rows


def findings_matrix(df: Any, by: str | None = None, window: int = 1000, *,
                    alpha: float = ALPHA, holm_adjust: bool = False, windows: Sequence[int] = ()) -> Any:
    """Rows = variants (values of column ``by``, or one row), columns = the findings, the
    number of comparisons behind each row (``comparisons``) and the number in the whole
    matrix (``comparisons_total``, the family of the Holm adjustment when ``holm_adjust``).
    ``df``: a pandas table, or results folders (read variant by variant, :func:`read_runs`)."""
    import pandas as pd

    want = (window, *windows)
    if isinstance(df, list | tuple) and all(isinstance(x, str | Path) for x in df):
        variants: Iterable[tuple[Any, list[Run]]] = read_runs(df, want, by)
    else:
        variants = runs_from_frame(df, want, by)
    return pd.DataFrame(matrix_rows(variants, window, alpha=alpha, holm_adjust=holm_adjust, windows=windows))

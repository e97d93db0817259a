"""Paired comparisons (stats.py) and the geometric references (reference.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import PAPER_LAYOUT
from scipy import stats as sps

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis import stats as S


def test_paired_t_matches_scipy_and_its_interval_covers_the_mean() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(100, 10, 20)
    b = a + rng.normal(2, 1, 20)
    x = S.paired_t(b - a)
    ref = sps.ttest_rel(b, a)
    assert x.p == pytest.approx(ref.pvalue) and x.pairs == 20 and x.method == "t"
    half = sps.t.ppf(0.975, 19) * np.std(b - a, ddof=1) / math.sqrt(20)
    assert (x.lo, x.hi) == pytest.approx((x.diff - half, x.diff + half))
    # the same shift without pairing drowns in the between-seed spread
    assert S.welch_t(a, b).p > 0.05 > x.p


def test_t_is_stricter_than_two_standard_errors_for_few_seeds() -> None:
    # mean difference 2.05 standard errors with 20 seeds: the 2-SE rule calls it, t does not
    d = np.r_[np.full(10, 1.0), np.full(10, -1.0)]
    d = d + 2.05 * d.std(ddof=1) / math.sqrt(20)
    x = S.paired_t(d)
    assert x.diff > 2 * d.std(ddof=1) / math.sqrt(20)
    assert x.p > 0.05 and S.verdict(x) == 0


def test_holm_adjusts_step_down() -> None:
    p = np.array([0.01, 0.04, 0.03, np.nan, 0.005])
    adj = S.holm(p)
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 -> 0.02, 0.03, 0.06, 0.06 (monotone)
    np.testing.assert_allclose(adj[[4, 0, 2, 1]], [0.02, 0.03, 0.06, 0.06])
    assert math.isnan(adj[3])


def test_paired_bootstrap_of_a_curve_statistic() -> None:
    rng = np.random.default_rng(0)
    base = rng.normal(50, 10, (12, 1)) + np.zeros((12, 40))  # seeds differ a lot
    other = base + 3.0  # ... but the other method is 3 steps worse on every seed
    x = S.paired_bootstrap(base, other, lambda c: c.mean(axis=-1), 500)
    assert x.diff == pytest.approx(3.0) and x.lo == pytest.approx(3.0) and x.hi == pytest.approx(3.0)
    assert x.p == 0.0 and S.verdict(x) == 1
    # "never" on both sides gives no difference, not NaN arithmetic noise
    y = S.paired_bootstrap(base, other, lambda c: np.full(c.shape[:-1], np.inf), 50)
    assert math.isnan(y.lo)


def test_common_seeds_pairs_rows_by_seed() -> None:
    ia, ib = S.common_seeds([3, 1, 2], [2, 3, 7])
    assert [3, 1, 2][ia[0]] == [2, 3, 7][ib[0]] == 2 and len(ia) == 2


def test_closure_and_optimum_from_the_geometry() -> None:
    from dynrl_cli.analysis.reference import change_reference, path_length
    from dynrl_cli.world.layout import load_layout
    from dynrl_cli.world.schedule import progress

    lay = load_layout(PAPER_LAYOUT)
    ref = change_reference(lay, "extend", 100, 175, 500, 25.0, 25.0, 1000)
    assert ref.before == pytest.approx(path_length(lay, 0.0, 25.0) / 25.0)
    assert ref.after == pytest.approx(path_length(lay, 1.0, 25.0) / 25.0) and ref.after > 2 * ref.before
    # the closure is the first episode whose path differs from the pre-change one (beyond the
    # grid's error), the same episode as the world's closure, which dynrl layout prints
    # (on the world's fine grid: the 2.5 mm grid of the optimum already shuts a 50.6 mm gap)
    from dynrl_cli.world.closure import closure_episode, differs
    from dynrl_cli.world.closure import path_length as fine_length

    assert ref.closure == closure_episode(lay, "extend", 100, 175, 25.0) == 100 + 117
    l0 = fine_length(lay, 0.0, 25.0)
    assert not differs(l0, fine_length(lay, progress("extend", ref.closure - 1, 100, 175), 25.0))
    assert differs(l0, fine_length(lay, progress("extend", ref.closure, 100, 175), 25.0))
    assert ref.optimum(ref.closure - 1) == ref.before and ref.optimum(ref.closure) == ref.after
    ab = change_reference(lay, "abrupt", 100, 175, 500, 25.0, 25.0, 1000)
    assert ab.closure == 100
    ret = change_reference(lay, "retract", 100, 175, 100, 25.0, 25.0, 1000)
    assert ret.closure == ref.closure and 375 < ret.reopen <= 550
    assert M.excess_over(np.full(1000, 40.0), 100, np.where(np.arange(1000) >= ref.closure, ref.after, ref.before)) \
        == pytest.approx((ref.closure - 100) * (40 - ref.before) + (1000 - ref.closure) * (40 - ref.after))


# --- scipy in place of the hand-written statistics: the same numbers ----------------------

DOCS = Path(__file__).resolve().parents[1] / "docs" / "figures"


def _old_paired_t(d: np.ndarray, level: float = 0.95) -> tuple[float, float, float, float]:
    """The formulas stats.paired_t had before it called scipy.stats (mean, lo, hi, p)."""
    from scipy.special import stdtr, stdtrit

    n, m = d.size, float(d.mean())
    se = float(d.std(ddof=1)) / math.sqrt(n)
    half = float(stdtrit(n - 1, 0.5 + level / 2)) * se
    return m, m - half, m + half, float(2 * stdtr(n - 1, -abs(m / se)))


def _old_welch_t(x: np.ndarray, y: np.ndarray, level: float = 0.95) -> tuple[float, float, float, float]:
    from scipy.special import stdtr, stdtrit

    m = float(y.mean() - x.mean())
    va, vb = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (x.size - 1) + vb ** 2 / (y.size - 1))
    half = float(stdtrit(df, 0.5 + level / 2)) * se
    return m, m - half, m + half, float(2 * stdtr(df, -abs(m / se)))


def _old_rank(v: np.ndarray, higher_is_better: bool) -> np.ndarray:
    key = -v if higher_is_better else v
    out = np.full(v.shape, np.nan)
    ok = ~np.isnan(key)
    k = key[ok]
    out[ok] = [1.0 + float(np.sum(k < x)) for x in k]
    return out


def _same_printed(a: float, b: float) -> bool:
    """Equal as the tables print them (``.6g``) and within 1e-9 of each other."""
    return f"{a:.6g}" == f"{b:.6g}" and (a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b)))


def test_scipy_tests_give_the_numbers_of_the_formulas_they_replace() -> None:
    """On many random samples (sizes, scales and ties as in the tables), ttest_rel and
    ttest_ind(equal_var=False) with their confidence intervals print as the hand-written
    t formulas did, at the tables' 6 significant digits and the findings' 1 decimal."""
    rng = np.random.default_rng(7)
    for i in range(600):
        n = int(rng.integers(2, 41))
        scale = 10 ** rng.uniform(-2, 4)
        d = rng.normal(rng.normal() * scale, scale, n)
        if i % 5 == 0:
            d = np.round(d)  # step counts: ties
        if d.std(ddof=1) == 0:
            continue
        got = S.paired_t(d)
        want = _old_paired_t(d)
        for g, w in zip((got.diff, got.lo, got.hi, got.p), want, strict=True):
            assert _same_printed(g, w) and f"{g:+.1f}" == f"{w:+.1f}", (i, g, w)
        y = rng.normal(rng.normal() * scale, scale * rng.uniform(0.3, 3), int(rng.integers(2, 31)))
        got = S.welch_t(d, y)
        want = _old_welch_t(d, y)
        for g, w in zip((got.diff, got.lo, got.hi, got.p), want, strict=True):
            assert _same_printed(g, w) and f"{g:+.1f}" == f"{w:+.1f}", (i, g, w)


def test_mad_and_ranks_from_scipy_are_the_hand_written_ones() -> None:
    from dynrl_cli.analysis.classify import robust_sd

    rng = np.random.default_rng(3)
    for _ in range(500):
        x = rng.normal(0, 10 ** rng.uniform(-3, 3), int(rng.integers(1, 200)))
        assert robust_sd(x) == float(1.4826 * np.median(np.abs(x - np.median(x))))
        v = np.round(rng.normal(0, 3, int(rng.integers(1, 12))))
        v[rng.random(v.size) < 0.2] = np.nan
        v[rng.random(v.size) < 0.1] = np.inf
        for hi in (False, True):
            np.testing.assert_array_equal(M.rank(v, hi), _old_rank(v, hi))
    np.testing.assert_array_equal(M.rank([2.0, 1.0, 1.0, np.inf, np.nan]), [3.0, 1.0, 1.0, 4.0, np.nan])


def _ulp(text: str) -> float:
    """Half a unit in the last digit of a number as printed (``.6g``)."""
    mant = text.lower().split("e")[0].lstrip("+-")
    exp = int(text.lower().split("e")[1]) if "e" in text.lower() else 0
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return 0.5 * 10.0 ** (exp - decimals)


@pytest.mark.parametrize("path", sorted(DOCS.glob("*/paired.csv")), ids=lambda p: p.parent.name)
def test_every_committed_t_row_is_reproduced_to_its_printed_digits(path: Path) -> None:
    """Each t row of the committed paired.csv: a sample of ``pairs`` differences with the
    printed mean and the spread the printed interval implies, put through paired_t (now
    scipy), gives the printed diff, diff_lo, diff_hi and p to their printed digits (the
    inputs' own rounding bounds how far p can move)."""
    import csv

    rows = [r for r in csv.DictReader(path.open()) if r["interval"] == "t" and r["p"] not in ("", "0")]
    assert rows
    for r in rows:
        n = int(r["pairs"])
        m, lo, hi = float(r["diff"]), float(r["diff_lo"]), float(r["diff_hi"])
        if lo == hi:
            # every pair's difference the same (two identical runs over the window, e.g. a
            # detector that never fired there): no spread to rebuild a sample from; the
            # test of a constant sample is what the row says
            x = S.paired_t(np.full(n, m))
            assert (x.diff, x.lo, x.hi) == (m, m, m) and x.p == float(r["p"]) == 1.0, r
            continue
        tq = float(sps.t.ppf(0.975, n - 1))
        z = np.r_[np.ones(n // 2), -np.ones(n - n // 2)]
        z = (z - z.mean()) / z.std(ddof=1)  # mean 0, sd 1
        sd = (hi - lo) / 2 / tq * math.sqrt(n)
        x = S.paired_t(m + sd * z)
        tol = _ulp(r["diff_lo"]) + _ulp(r["diff_hi"]) + _ulp(r["diff"])
        assert abs(x.diff - m) <= _ulp(r["diff"]) and abs(x.lo - lo) <= tol and abs(x.hi - hi) <= tol, r
        # p over every sample the printed (rounded) numbers allow
        spread = (_ulp(r["diff_lo"]) + _ulp(r["diff_hi"])) / 2 / tq * math.sqrt(n)
        ps = [S.paired_t(mm + ss * z).p for mm in (m - _ulp(r["diff"]), m + _ulp(r["diff"]))
              for ss in (sd - spread, sd + spread)]
        p = float(r["p"])
        assert min(ps) - _ulp(r["p"]) <= p <= max(ps) + _ulp(r["p"]), (r, ps)

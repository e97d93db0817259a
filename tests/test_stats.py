"""Paired comparisons (stats.py) and the geometric references (reference.py)."""

from __future__ import annotations

import math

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

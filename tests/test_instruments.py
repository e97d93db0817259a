"""References from controls, fixed-window areas and the detection scores' null."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynrl_cli.analysis import adaptation as A
from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis.common import MetricParams
from dynrl_cli.analysis.groups import Group


@pytest.fixture(scope="module")
def res(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A Results of the paper's room (its geometry is all the references need)."""
    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.synthetic import write_synthetic

    d = tmp_path_factory.mktemp("syn")
    write_synthetic(d, seeds=2, starts=(20,), episodes=40, duration=10, nochange=True)
    return report.load_results(d)


def _group(method: str, kind: str, start: int, steps: np.ndarray, detector: str | None = None) -> Group:
    r = steps.shape[0]
    return Group(method, kind, start, 175, (), np.arange(r), [f"{method}-{kind}-{start}-s{i}" for i in range(r)],
                 steps_=steps, detections_=np.zeros_like(steps), truncated_=np.zeros(steps.shape, bool),
                 entropy_=np.full(steps.shape, 0.5), detector=detector or ("none" if method == "QL" else "macd"))


def _settling(level: float, episodes: int, seeds: int = 6, start: int | None = None, before: float = 20.0,
              seed: int = 0) -> np.ndarray:
    """Steps of ``seeds`` runs: ``before`` until ``start`` (if given), then a decay from
    900 towards ``level``, with a little noise."""
    rng = np.random.default_rng(seed)
    e = np.arange(episodes, dtype=float)
    s0 = 0 if start is None else start
    curve = np.where(e < s0, before, level + 880.0 * np.exp(-(e - s0) / 150.0))
    return curve[None, :] + rng.normal(0, 1.0, (seeds, episodes))


def test_the_recovery_level_comes_from_the_post_change_room_control(res) -> None:  # type: ignore[no-untyped-def]
    """A QL that settles at 95 steps after the change, as the same QL learning the closed
    room from episode 0 does: against the old level (the no-change final level 19 x
    rho 2.23 = 42.5) it never recovers; against the post-change control it does."""
    p = MetricParams(n_boot=50)
    T = 2500
    changed = _group("QL", "extend", 500, _settling(95.0, T, start=500))
    nochange = _group("QL", "none", 1500, np.full((6, T), 19.0))
    closed = _group("QL", "abrupt", 0, _settling(95.0, T, seed=1))
    assert closed.closed_room and not changed.closed_room
    assert A.closed_control_of(changed, [changed, nochange, closed]) is closed
    old = A.recovery_levels(res, [changed, nochange], p)[A.block_key(changed)]
    new = A.recovery_levels(res, [changed, nochange, closed], p)[A.block_key(changed)]
    assert old.basis.startswith("no-change") and 40 < old.level < 45
    assert new.basis == "post-change control final level (QL)" and abs(new.level - 95.0) < 1.0
    curve = M.smooth(changed.steps.mean(0), p.smooth)
    assert M.recovery_episodes(curve, changed.end, old.level, p.tol) == math.inf
    rec = float(M.recovery_episodes(curve, changed.end, new.level, p.tol))
    assert math.isfinite(rec) and 0 < rec < T - changed.end
    # the control gets no level of its own and the paired comparison of recovery is finite
    assert A.block_key(closed) not in A.recovery_levels(res, [changed, nochange, closed], p)
    from dynrl_cli.analysis import paired

    pd_ = _group("PD", "extend", 500, _settling(95.0, T, start=500, seed=2))
    out = paired.compare(res, changed, pd_, [changed, pd_, nochange, closed], p, new)
    assert math.isfinite(out["recovery"].diff) and math.isfinite(out["recovery"].p)


def test_one_level_for_every_method_of_a_change_qls_control_first(res) -> None:  # type: ignore[no-untyped-def]
    """PD's own closed-room control settles worse (false alarms): the level is QL's, the
    same for PD and QL, so PD cannot recover sooner by having a worse control."""
    p = MetricParams(n_boot=20)
    T = 1500
    ql = _group("QL", "extend", 100, _settling(90.0, T, start=100))
    pd_ = _group("PD", "extend", 100, _settling(110.0, T, start=100))
    ql_c = _group("QL", "abrupt", 0, _settling(90.0, T))
    pd_c = _group("PD", "abrupt", 0, _settling(120.0, T))
    groups = [ql, pd_, ql_c, pd_c]
    assert A.closed_control_of(pd_, groups) is ql_c
    lev = A.recovery_levels(res, groups, p)[A.block_key(pd_)]
    assert abs(lev.level - 90.0) < 1.0
    assert M.recovery_episodes(M.smooth(pd_.steps.mean(0), p.smooth), pd_.end, lev.level, p.tol) == math.inf


def test_fixed_window_areas_from_the_closure(res) -> None:  # type: ignore[no-untyped-def]
    T = 1600
    g = _group("QL", "extend", 100, _settling(95.0, T, start=100))
    ref = A.reference_of(res, g)
    assert ref.closure == 217  # t_ES + 117 in the paper's room
    a = A.run_area_window(g, ref, 1000)
    o = A.optimum_curve(ref, T)
    want = np.clip(g.steps[:, 217:1217] - o[217:1217], 0, None).sum(axis=1)
    np.testing.assert_allclose(a, want)
    assert np.isnan(A.run_area_window(g, ref, 1500)).all()  # the window does not fit: not a shorter sum
    closed = _group("QL", "abrupt", 0, g.steps - 5.0)
    seeds, v = A.run_area_window_vs_closed(g, closed, ref, 1000)
    np.testing.assert_allclose(v, 5.0 * 1000)
    assert seeds.tolist() == list(range(6))


def test_the_permutation_null_is_the_base_rate_among_visited_states() -> None:
    S = 400
    affected = np.zeros(S, bool)
    affected[:131] = True
    visited = np.zeros(S, bool)
    visited[:200] = True  # as below the wall: 131 of the 200 visited states are affected
    rng = np.random.default_rng(0)
    detected = np.zeros(S, bool)
    detected[rng.choice(200, 12, replace=False)] = True
    p0, r0 = M.permutation_null(detected, visited, affected)
    assert p0 == pytest.approx(131 / 200) and r0 == pytest.approx(12 * 0.655 / 131)
    # the exact null is the mean of random placements among the visited states
    sims = [affected[rng.choice(200, 12, replace=False)].mean() for _ in range(4000)]
    assert abs(np.mean(sims) - p0) < 0.01
    # a detector firing at random below the wall scores its null on average: precision - null ~ 0
    runs = []
    for _ in range(400):
        d = np.zeros(S, bool)
        d[rng.choice(200, 12, replace=False)] = True
        runs.append(affected[d].mean() - M.permutation_null(d, visited, affected)[0])
    assert abs(np.mean(runs)) < 0.01
    assert math.isnan(M.permutation_null(np.zeros(S, bool), visited, affected)[0])
    q0 = np.zeros((S, 8))
    q1 = q0.copy()
    q1[[3, 7], 2] = 0.5
    assert np.flatnonzero(M.visited_between(q0, q1)).tolist() == [3, 7]


def test_detection_scores_report_the_null_from_the_snapshots(tmp_path: Path) -> None:
    """A folder whose runs detect only affected states: precision 1 against a null equal
    to the share of affected states among those visited in the window."""
    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.synthetic import write_synthetic
    from dynrl_cli.analysis.tables import detection_scores
    from dynrl_cli.experiment import store

    d = tmp_path / "syn"
    write_synthetic(d, seeds=2, methods=("PD",), starts=(50,), episodes=500, duration=20)
    r = report.load_results(d)
    g = [x for x in report.build_groups(r) if x.changes][0]
    aff = r.affected("extend", None)
    a_idx, n_idx = np.flatnonzero(aff), np.flatnonzero(~aff)
    visited = np.r_[a_idx[:30], n_idx[:20]]  # 30 affected of 50 visited
    for key in g.run_keys:
        f = d / store.SNAPSHOTS / f"{key}.npz"
        eps = np.array([49, 69, 269, 499])
        q = np.zeros((4, aff.size, 8))
        q[2:, visited, 1] = 1.0  # changed between after 49 and after 269: visited in [50, 270)
        events = np.array([[60, a_idx[0]], [61, a_idx[1]], [300, n_idx[0]]], dtype=np.int32)
        counts = np.zeros((4, aff.size), np.int64)
        store.write_npz(f, episodes=eps, q=q, detections=counts, events=events,
                        events_dropped=np.array(0, dtype=np.int64))
    sc = detection_scores(r, g, MetricParams(n_boot=20))
    np.testing.assert_allclose(sc.precision, 1.0)
    np.testing.assert_allclose(sc.precision_null, 30 / 50)
    np.testing.assert_allclose(sc.recall_null, 2 * (30 / 50) / aff.sum())
    assert sc.null_exact and (sc.visited == 50).all()


def test_the_classification_is_calibrated_so_the_no_change_runs_are_static() -> None:
    """A no-change entropy curve with a slow bump after episode 600 (late-learning drift)
    is typed a change by the noise-scaled thresholds alone; calibrated on it, it is static,
    while a change whose rise is five times larger is still found."""
    from dynrl_cli.analysis.classification import calibrate
    from dynrl_cli.analysis.classify import ClassifyParams, classify

    rng = np.random.default_rng(0)
    T = 1500
    e = np.arange(T, dtype=float)
    base = 0.3 + 0.6 * np.exp(-e / 200.0)
    bump = 0.05 * np.exp(-((e - 700.0) / 60.0) ** 2)
    control = base + bump + rng.normal(0, 0.002, (8, T))
    windows = [(600, 775), (1000, 1175)]
    p = ClassifyParams()
    ref = control.mean(0)
    assert classify(ref, 600, 775, ref, p).label.startswith("(a)")  # uncalibrated: a false positive
    cal = calibrate(control, windows, p)
    assert cal.false_positive == 0.5 and cal.windows == 2  # one of the two windows flagged
    assert cal.rise_min > 0.03  # 1.1 x the bump as the smoothed curve shows it in the window
    assert classify(ref, 600, 775, ref, p, cal.rise_min).label == "(b)"
    changed = base + 0.25 * (e >= 620) * np.exp(-np.maximum(0, e - 620) / 300.0)
    assert classify(changed, 600, 775, ref, p, cal.rise_min).label.startswith("(a)")
    off = calibrate(control, windows, ClassifyParams(control_margin=0.0))
    assert off.rise_min == 0.0
    assert 0.0 <= cal.false_positive_heldout <= 1.0


def test_a_post_change_control_leaves_the_paper_figures_and_is_not_ranked_or_paired(res) -> None:  # type: ignore[no-untyped-def]
    """The changed room from episode 0 is a control: the table stays the paper's case
    (figs. 2-5, entropy and policy per method), the control is drawn as the asymptote of
    figs. 2/3, and it gets no paired comparison and no rank."""
    from dynrl_cli.analysis import figures, paired, tables

    T = 400
    gs = [_group("QL", "extend", 100, _settling(95.0, T, start=100)),
          _group("PD", "extend", 100, _settling(96.0, T, start=100, seed=3)),
          _group("QL", "abrupt", 0, _settling(95.0, T, seed=1)),
          _group("PD", "abrupt", 0, _settling(97.0, T, seed=2))]
    assert figures.paper_only(gs) and all(not g.closed_room for g in figures.paper_view(gs))
    from dynrl_cli.analysis.classify import ClassifyParams

    names = [n for n, _ in figures.figure_jobs(res, gs, [], MetricParams(), ClassifyParams(), False, fig1=False)]
    assert names[:4] == ["fig2_steps_ql", "fig3_steps_pd", "fig4_detections_pd", "fig5_paired_pd_ql"]
    assert not any("abrupt" in n or "compare" in n for n in names)
    p = MetricParams(n_boot=20, band_boot=20)
    fig = figures.figure_steps(res, [gs[0]], p, False, [], closed=gs[2])
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert any(lab.startswith("changed room from episode 0 (QL): final level") for lab in labels)
    rows = paired.paired_rows(res, gs, p, [])
    assert {r["change_start"] for r in rows} == {100}
    summ = [{"change_kind": g.kind, "change_start": g.start, "change_duration": g.duration, "detector": g.detector,
             "method": g.method, "runs": 6, "recovery": 1.0, "area": 1.0, "f1": 0.0, "precision": 0.0, "recall": 0.0,
             "detection_delay": 0.0, "false_alarm_rate": 0.0, "detected_runs": 0} for g in gs]
    assert {r["change_start"] for r in tables.ranking_rows(summ, [])} == {100}


def test_the_docs_tables_are_generated_between_their_markers(tmp_path: Path) -> None:
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("results_tables", Path(__file__).parents[1] / "docs" / "scripts"
                                                  / "results_tables.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["results_tables"] = mod
    spec.loader.exec_module(mod)
    (tmp_path / "findings.csv").write_text(
        "variant,F1 later change,F2 PD less,holds,comparisons,comparisons_total,window,criterion\n"
        "all,holds: QL 1; PD 2,contradicted: PD-QL +3,1,7,7,1000,\"paired t, Holm\"\n")
    mod.TABLES["t/findings"] = lambda: mod.findings(tmp_path)
    notes: list[str] = []
    page = "a\n<!-- generated: t/findings -->\nold\n<!-- end generated -->\nb\n<!-- generated: t/none -->\nx\n" \
           "<!-- end generated -->\n"
    out = mod.render(page, notes)
    assert "| F2 PD less | **contradicted** | PD-QL +3 |" in out and "\nold\n" not in out
    assert out.startswith("a\n<!-- generated: t/findings -->\n| finding |") and out.endswith(
        "<!-- generated: t/none -->\nx\n<!-- end generated -->\n")
    assert notes == ["t/none: no such table; left as it is"]
    assert mod.render(out, []) == out  # the same CSVs give the same page

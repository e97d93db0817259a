"""The findings matrix on synthetic tables whose verdicts are known by construction."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from dynrl_cli.analysis.findings import FINDINGS, evaluate, findings_matrix, influence


def _table(bump: dict[tuple[str, int], float], det_window: dict[int, int], det_before: int,
           late_rise: bool) -> pd.DataFrame:
    """5000 episodes, 2 seeds; steps 20 everywhere, plus ``bump`` extra steps per episode
    in the 1000 episodes after each change; detections placed as asked."""
    rows = []
    E = np.arange(5000)
    for seed in (0, 1):
        for method in ("QL", "PD"):
            for start in (50, 500, 1500):
                steps = np.full(5000, 20)
                steps[start:start + 1000] += int(bump[(method, start)])
                det = np.zeros(5000, dtype=int)
                if method == "PD":
                    det[start + 100] = det_window[start]
                    det[start // 2] = det_before if start == 1500 else 0
                rows.append(pd.DataFrame({"method": method, "change_kind": "extend",
                                          "change_start": start, "change_duration": 175,
                                          "seed": seed, "episode": E, "steps": steps,
                                          "detections": det}))
            det = np.zeros(5000, dtype=int)
            if method == "PD":
                det[2000] = 1
                det[4000] = 3 if late_rise else 0
            rows.append(pd.DataFrame({"method": method, "change_kind": "none", "change_start": 1500,
                                      "change_duration": 175, "seed": seed, "episode": E,
                                      "steps": np.full(5000, 20), "detections": det}))
    return pd.concat(rows, ignore_index=True)


GOOD = {("QL", 50): 10, ("QL", 500): 20, ("QL", 1500): 40,
        ("PD", 50): 5, ("PD", 500): 10, ("PD", 1500): 20}


def test_all_findings_hold_by_construction() -> None:
    df = _table(GOOD, {50: 1, 500: 2, 1500: 4}, det_before=0, late_rise=True)
    assert influence(df, "QL", 1500) == 40
    v = evaluate(df)
    assert [v[f].verdict for f in FINDINGS] == ["holds"] * 5


def test_findings_fail_by_construction() -> None:
    # QL's influence is flat (20, 20, 20); PD's rises (40, 45, 50) but is worse than QL's
    bad = {("QL", 50): 20, ("QL", 500): 20, ("QL", 1500): 20,
           ("PD", 50): 40, ("PD", 500): 45, ("PD", 1500): 50}
    df = _table(bad, {50: 4, 500: 2, 1500: 1}, det_before=30, late_rise=False)
    v = evaluate(df)
    assert v[FINDINGS[0]].verdict == "partly"  # PD increasing, QL unclear (flat)
    # each of the others is significantly the other way: the data contradict it
    assert v[FINDINGS[1]].verdict == "contradicted"
    assert v[FINDINGS[2]].verdict == "contradicted"
    assert v[FINDINGS[3]].verdict == "contradicted"
    assert v[FINDINGS[4]].verdict == "contradicted"


def test_matrix_by_variant() -> None:
    a = _table(GOOD, {50: 1, 500: 2, 1500: 4}, 0, True).assign(variant="a")
    b = _table(GOOD, {50: 4, 500: 2, 1500: 1}, 0, True).assign(variant="b")
    m = findings_matrix(pd.concat([a, b]), by="variant")
    assert m.variant.tolist() == ["a", "b"]
    assert m.holds.tolist() == [5, 4]
    assert m.loc[1, FINDINGS[2]].startswith("contradicted")  # detections fall 4 -> 2 -> 1


def test_findings_command(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from dynrl_cli.cli import app

    df = _table(GOOD, {50: 1, 500: 2, 1500: 4}, det_before=0, late_rise=True)
    (tmp_path / "res" / "runs").mkdir(parents=True)
    df.assign(run_key="k").to_parquet(tmp_path / "res" / "runs" / "k.parquet")
    out = tmp_path / "m.csv"
    res = CliRunner().invoke(app, ["findings", str(tmp_path / "res"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "holds" in res.output and out.is_file()
    assert pd.read_csv(out).holds.tolist() == [5]
    bad = CliRunner().invoke(app, ["findings", str(tmp_path / "nowhere")])
    assert bad.exit_code == 1 and "not found" in bad.output and "Traceback" not in bad.output


def test_comparisons_need_more_than_noise() -> None:
    from dynrl_cli.analysis.findings import _compare, _verdict

    rng = np.random.default_rng(0)
    a = rng.normal(100, 10, 20)
    assert _compare(a, a + 0.5, paired=False) == 0  # within noise: unclear
    assert _compare(a, a + 0.5, paired=True) == 1  # but a consistent paired shift shows
    assert _compare(a, a - 30, paired=False) == -1
    assert _verdict([1, 1]) == "holds" and _verdict([1, 0]) == "partly"
    assert _verdict([1, -1]) == "not" and _verdict([0, 0]) == "not"
    assert _verdict([0, -1]) == "contradicted" and _verdict([-1]) == "contradicted"


def _noisy(shift: float, seeds: int = 8) -> pd.DataFrame:
    """QL and PD at two starts with seed-level noise shared by both methods; PD's excess
    over QL is ``shift`` steps per episode in the window after each change."""
    rng = np.random.default_rng(3)
    rows = []
    E = np.arange(2000)
    for seed in range(seeds):
        level = rng.normal(30, 8)  # shared by QL and PD of this seed
        for method in ("QL", "PD"):
            for start in (50, 500):
                steps = np.full(2000, 20.0)
                steps[start:start + 1000] += level + (shift if method == "PD" else 0.0) + start / 50
                rows.append(pd.DataFrame({"method": method, "change_kind": "extend", "change_start": start,
                                          "change_duration": 175, "seed": seed, "episode": E, "steps": steps,
                                          "detections": 0}))
    return pd.concat(rows, ignore_index=True)


def test_pd_minus_ql_is_paired_by_seed() -> None:
    from dynrl_cli.analysis.findings import pd_minus_ql

    d = pd_minus_ql(_noisy(-2.0))
    assert d.change_start.tolist() == [50, 500]
    # the seed-level noise cancels in the paired difference: exactly -2 with a zero-width interval
    np.testing.assert_allclose(d.pd_minus_ql, [-2.0, -2.0])
    np.testing.assert_allclose(d.lo, d.hi)
    v = evaluate(_noisy(-2.0))
    assert v[FINDINGS[1]].verdict == "holds" and "-2.0" in v[FINDINGS[1]].number


def test_the_matrix_counts_its_comparisons_and_can_adjust() -> None:
    df = _table(GOOD, {50: 1, 500: 2, 1500: 4}, det_before=0, late_rise=True)
    m = findings_matrix(df)
    # F1: 2 methods x 2 steps, F2: 3 starts, F3: 2 steps, F4: 1, F5: 1
    assert m.comparisons.tolist() == [11] and m.comparisons_total.tolist() == [11]
    assert "paired t" in m.criterion.iloc[0]
    h = findings_matrix(df, holm_adjust=True)
    assert "Holm" in h.criterion.iloc[0] and h.holds.tolist() == [5]


def _write_runs(df: pd.DataFrame, folder_of: Callable[[pd.DataFrame], Path]) -> None:
    """One Parquet file per run of ``df`` (variant, method, change, seed), in the results
    folder ``folder_of(run's rows)``."""
    keys = ["variant", "method", "change_kind", "change_start", "seed"]
    for i, (_, part) in enumerate(df.groupby(keys)):
        folder = folder_of(part) / "runs"
        folder.mkdir(parents=True, exist_ok=True)
        part.assign(run_key=f"r{i:03d}").to_parquet(folder / f"r{i:03d}.parquet", index=False)


def test_read_variant_by_variant_from_folders_equals_the_whole_table(tmp_path: Path) -> None:
    """The folders are read run by run (each reduced to its window sums): the matrix and
    the PD - QL rows are those of the whole table in memory."""
    from dynrl_cli.analysis.findings import findings_matrix, matrix_rows, pd_minus_ql, pd_minus_ql_rows
    from dynrl_cli.analysis.findings_runs import read_runs

    a = _table(GOOD, {50: 1, 500: 2, 1500: 4}, 0, True).assign(variant="a")
    b = _noisy(-2.0).assign(variant="b")
    df = pd.concat([a, b], ignore_index=True)
    _write_runs(df, lambda part: tmp_path / ("ctl" if part.change_kind.iloc[0] == "none" else "sweep"))
    dirs = [tmp_path / "sweep", tmp_path / "ctl"]
    streamed = findings_matrix(dirs, by="variant", holm_adjust=True)
    whole = findings_matrix(df, by="variant", holm_adjust=True)
    pd.testing.assert_frame_equal(streamed, whole)
    assert streamed.variant.tolist() == ["a", "b"] and streamed.holds.tolist()[0] == 5
    variants = dict(read_runs(dirs, 1000, "variant"))
    assert sum(len(r.sums) for r in variants["a"]) < 10 * len(variants["a"])  # a few sums per run, no curve
    pd.testing.assert_frame_equal(pd.DataFrame(pd_minus_ql_rows(variants["b"])),
                                  pd_minus_ql(df[df.variant == "b"]))
    assert matrix_rows(read_runs(dirs, 1000, "variant"))[1]["variant"] == "b"


def test_reaction_sweep_rows_take_the_reference_ql_and_are_split_by_change_kind(tmp_path: Path) -> None:
    """A sweep whose rows are PD settings and whose QL runs are a row of their own (here in
    another folder), with two kinds of change: each (row, kind) is one variant, compared
    with the reference row's QL runs of the same kind, start and duration, and its
    verdicts are those of the same runs in one table with their QL."""
    from dynrl_cli.analysis.findings import matrix_rows
    from dynrl_cli.analysis.findings_runs import read_runs

    good = _table(GOOD, {50: 1, 500: 2, 1500: 4}, 0, True)
    # the goal change: QL and PD swap their bumps, so PD is the more influenced there
    swapped = {(m, s): GOOD[("PD" if m == "QL" else "QL", s)] for m, s in GOOD}
    goal = _table(swapped, {50: 1, 500: 2, 1500: 4}, 0, True)
    goal = goal[goal.change_kind != "none"].assign(change_kind="goal")
    df = pd.concat([good, goal], ignore_index=True).assign(detector="macd")
    rows = pd.concat([df[df.method == "QL"].assign(variant="ql"), df[df.method == "PD"].assign(variant="react")])
    _write_runs(rows, lambda part: tmp_path / ("base" if part.variant.iloc[0] == "ql" else "react"))
    dirs = [tmp_path / "react", tmp_path / "base"]

    got = {r["variant"]: r for r in matrix_rows(read_runs(dirs, 1000, "variant,detector", reference="ql"))}
    assert sorted(got) == ["ql/macd/extend", "ql/macd/goal", "react/macd/extend", "react/macd/goal"]
    assert got["react/macd/extend"]["ql_from"] == "ql" and got["ql/macd/extend"]["ql_from"] == ""
    for name, table in (("react/macd/extend", good), ("react/macd/goal", pd.concat([goal, good[good.change_kind ==
                                                                                                "none"]]))):
        want = evaluate(table)
        assert [got[name][f] for f in FINDINGS] == [want[f].cell() for f in FINDINGS], name
    assert got["react/macd/extend"][FINDINGS[1]].startswith("holds")
    assert got["react/macd/goal"][FINDINGS[1]].startswith("contradicted")  # PD more influenced
    # without a reference the rows have no QL to compare with
    alone = {r["variant"]: r for r in matrix_rows(read_runs(dirs, 1000, "variant,detector"))}
    assert alone["react/macd/extend"][FINDINGS[1]].startswith("n/a")


def test_without_controls_both_methods_are_measured_from_qls_level_before_the_change() -> None:
    """Without no-change runs, influence is taken over QL's steps before the change (same
    seed) for both methods: PD starting worse (30 steps against QL's 20, from false
    alarms) and ending at QL's level after the change is not less influenced."""
    rows = []
    for seed in range(4):
        for method, before in (("QL", 20), ("PD", 30)):
            for start in (500, 1500):
                steps = np.full(2500, before, dtype=float) + 0.1 * seed
                steps[start:start + 1000] = 40 + 0.3 * ((seed * 7 + start) % 5)
                rows.append(pd.DataFrame({"method": method, "change_kind": "extend", "change_start": start,
                                          "change_duration": 175, "seed": seed, "episode": np.arange(2500),
                                          "steps": steps, "detections": 0}))
    df = pd.concat(rows, ignore_index=True)
    q, p = influence(df, "QL", 1500), influence(df, "PD", 1500)
    assert abs(q - p) < 1e-9 and abs(q - 20.5) < 1.0  # one reference: QL's 20 (+ seed offsets)
    assert evaluate(df)[FINDINGS[1]].verdict == "not"


def _own_control_case(seeds: int = 6) -> pd.DataFrame:
    """PD is 15 steps per episode worse than QL without a change (false alarms) and 8
    worse after the change: against its own no-change run it would look 7 less
    influenced; against QL's it is 8 more."""
    rows = []
    E = np.arange(3000)
    for seed in range(seeds):
        jitter = 0.2 * ((seed * 5) % 3)
        for method, nochange, after in (("QL", 20.0, 60.0), ("PD", 35.0, 68.0)):
            for start in (500, 1500):
                steps = np.full(3000, nochange + jitter)
                steps[start:] = after + jitter + 0.1 * seed
                rows.append(pd.DataFrame({"method": method, "change_kind": "extend", "change_start": start,
                                          "change_duration": 175, "seed": seed, "episode": E, "steps": steps,
                                          "detections": 0}))
            rows.append(pd.DataFrame({"method": method, "change_kind": "none", "change_start": 1500,
                                      "change_duration": 175, "seed": seed, "episode": E,
                                      "steps": np.full(3000, nochange + jitter), "detections": 0}))
    return pd.concat(rows, ignore_index=True)


def test_a_pd_worse_without_change_is_not_reported_less_influenced() -> None:
    """Influence is measured against QL's no-change run of the same seed for both
    methods: PD - QL is the raw difference of their steps after the change (+8), not
    PD's excess over its own worse control (-7)."""
    from dynrl_cli.analysis.findings import pd_minus_ql

    df = _own_control_case()
    d = pd_minus_ql(df)
    np.testing.assert_allclose(d.pd_minus_ql, [8.0, 8.0])
    v = evaluate(df)
    assert v[FINDINGS[1]].verdict == "contradicted", v[FINDINGS[1]].cell()
    assert influence(df, "PD", 500) > influence(df, "QL", 500)


def test_findings_1_and_2_are_judged_over_every_window_and_the_cell_names_where_it_changes() -> None:
    """F1 holds over the first 200 episodes after each change and reverses later: the
    verdict rests on the stated window and the cell names the windows where it differs."""
    from dynrl_cli.analysis.findings_runs import END

    rows = []
    E = np.arange(5000)
    for seed in range(4):
        for method in ("QL", "PD"):
            for start, early, late in ((50, 10.0, 30.0), (500, 20.0, 20.0), (1500, 30.0, 10.0)):
                steps = np.full(5000, 20.0 + 0.1 * seed)
                steps[start:start + 200] += early + 0.3 * seed
                steps[start + 200:] += late + 0.2 * ((seed * 3) % 4)
                rows.append(pd.DataFrame({"method": method, "change_kind": "extend", "change_start": start,
                                          "change_duration": 175, "seed": seed, "episode": E, "steps": steps,
                                          "detections": 0}))
            rows.append(pd.DataFrame({"method": method, "change_kind": "none", "change_start": 1500,
                                      "change_duration": 175, "seed": seed, "episode": E,
                                      "steps": np.full(5000, 20.0 + 0.1 * seed), "detections": 0}))
    df = pd.concat(rows, ignore_index=True)
    from dynrl_cli.analysis.findings import matrix_rows
    from dynrl_cli.analysis.findings_runs import runs_from_frame

    per: list[dict[str, object]] = []
    got = matrix_rows(runs_from_frame(df, (200, 1000, END)), 200, windows=(1000, END), windowed=per)[0]
    assert got[FINDINGS[0]].startswith("holds") and "[window 200; 1000: contradicted, end: contradicted]" in \
        got[FINDINGS[0]]
    assert {r["window"] for r in per} == {"200", "1000", "end"}
    main = [r for r in per if r["rests_on"]]
    assert main and all(r["window"] == "200" for r in main)
    f1_1000 = [r for r in per if r["window"] == "1000" and r["finding"] == "F1"]
    assert f1_1000 and all(float(r["diff"]) < 0 for r in f1_1000)  # type: ignore[arg-type]

"""The results index and filtered loader, the synthetic folders, and dynrl plot part by part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from dynrl_cli.analysis.results import load_results, run_index
from dynrl_cli.analysis.synthetic import SETTING_KEY, write_synthetic
from dynrl_cli.cli import app


@pytest.fixture(scope="module")
def syn(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("syn") / "r"
    n = write_synthetic(d, seeds=3, starts=(50, 150), settings=2, episodes=300, duration=40, nochange=True)
    assert n == 2 * 3 * 2 * 3  # methods x (2 starts + no change) x settings x seeds
    return d


def _full(d: Path) -> pd.DataFrame:
    return pa.concat_tables([pq.read_table(p) for p in sorted((d / "runs").glob("*.parquet"))]).to_pandas()


def test_synthetic_folders_are_valid_and_reproducible(syn: Path, tmp_path: Path) -> None:
    full = _full(syn)
    assert set(full.method) == {"QL", "PD"} and set(full.change_kind) == {"extend", "none"}
    assert full.groupby("run_key").episode.agg(["min", "max", "count"]).eq([0, 299, 300]).all().all()
    assert full[full.method == "QL"].detections.sum() == 0 and full[full.method == "PD"].detections.sum() > 0
    assert sorted(full[SETTING_KEY].unique()) == [0.05, 0.5]
    # the same call writes the same folder
    for name in ("one", "two"):
        write_synthetic(tmp_path / name, seeds=1, starts=(50,), episodes=300, duration=40)
    pd.testing.assert_frame_equal(_full(tmp_path / "one"), _full(tmp_path / "two"))


def test_the_index_has_one_row_per_run_from_the_footers(syn: Path) -> None:
    idx = run_index([syn])
    full = _full(syn)
    first = full.groupby("run_key").first().reset_index()
    assert idx.run_key.tolist() == sorted(first.run_key)
    for col in ("method", "change_kind", "change_start", "seed", SETTING_KEY):
        assert idx[col].tolist() == first.sort_values("run_key")[col].tolist()
    assert set(idx.episodes) == {300} and "steps" not in idx


def test_a_file_holding_two_runs_is_indexed_by_reading_it(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    t = pa.table({"run_key": ["a", "a", "b"], "method": ["QL", "QL", "PD"], "seed": [0, 0, 1],
                  "episode": [0, 1, 0], "steps": [3, 4, 5]})
    pq.write_table(t, tmp_path / "runs" / "x.parquet")
    idx = run_index([tmp_path])
    assert idx.run_key.tolist() == ["a", "b"] and idx.episodes.tolist() == [2, 1]
    assert idx.method.tolist() == ["QL", "PD"]


def test_load_results_returns_the_filtered_view(syn: Path) -> None:
    full = _full(syn)
    got = load_results(syn, methods="PD", starts=[150], seeds=(1, 3), episodes=(100, 200),
                       columns=["run_key", "seed", "episode", "steps"])
    want = full[(full.method == "PD") & (full.change_start == 150)  # with the no-change runs (nominal 150)
                & full.seed.between(1, 2) & (full.episode >= 100) & (full.episode < 200)]
    assert list(got.columns) == ["run_key", "seed", "episode", "steps"]
    key = ["run_key", "episode"]
    pd.testing.assert_frame_equal(got.sort_values(key).reset_index(drop=True),
                                  want[got.columns].sort_values(key).reset_index(drop=True))
    assert load_results(syn, kinds="none", methods="QL").change_kind.unique().tolist() == ["none"]
    assert load_results(syn, methods="nobody").empty


def test_plot_part_by_part_matches_the_whole_table_at_once(syn: Path) -> None:
    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.pipeline import plot_all

    res = report.load_results(syn)
    mp = report.MetricParams(n_boot=50, band_boot=20)
    loaded: list[int] = []

    def save(name: str, fig: object) -> None:  # how many groups hold curves while drawing
        loaded.append(sum(g.steps_ is not None for g in t_groups))

    t_groups = report.build_groups(res)
    import dynrl_cli.analysis.pipeline as P

    orig = P.build_groups
    P.build_groups = lambda res, notes=None: t_groups  # type: ignore[assignment]
    try:
        t = plot_all(res, mp, ClassifyParams(), False, save, [])  # type: ignore[arg-type]
    finally:
        P.build_groups = orig  # type: ignore[assignment]
    # two parts (one per setting) of 6 groups each; never more than one part in memory
    assert len(t_groups) == 12 and max(loaded) <= 6
    assert all(g.steps_ is None for g in t_groups)
    whole = report.summarize(res, report.build_groups(res), mp)
    for col in ("area", "area_vs_control", "recovery", "recovery_reference", "peak"):
        np.testing.assert_array_equal([r[col] for r in t.summary], [r[col] for r in whole])
    assert {r["comparisons"] for r in t.paired} == {sum(np.isfinite(r["p"]) for r in t.paired)}
    from dynrl_cli.analysis.paired import paired_rows

    at_once = paired_rows(res, report.build_groups(res), mp, t.varying)
    assert [(r["change_start"], r["metric"], repr(r["diff"])) for r in t.paired] == \
        [(r["change_start"], r["metric"], repr(r["diff"])) for r in at_once]


def test_plot_reads_a_control_folder(tmp_path: Path) -> None:
    a, b = tmp_path / "changes", tmp_path / "control"
    write_synthetic(a, seeds=2, starts=(50,), episodes=300, duration=40)
    write_synthetic(b, seeds=2, starts=(), episodes=300, duration=40, nochange=True)
    runner = CliRunner()
    res = runner.invoke(app, ["plot", str(a), "--control", str(b), "--out", str(tmp_path / "f"),
                              "--param", "metric.n_boot=50", "--param", "metric.band_boot=20"])
    assert res.exit_code == 0, res.output
    rows = pd.read_csv(tmp_path / "f" / "summary.csv")
    ch = rows[rows.change_kind == "extend"]
    assert set(rows.change_kind) == {"extend", "none"} and (ch.control_runs == 2).all()
    assert (ch.recovery_basis == "no-change final level x rho").all()
    assert np.isfinite(ch.area_vs_control).all()
    bad = runner.invoke(app, ["plot", str(a), "--control", str(a)])
    assert bad.exit_code == 1 and "same run key" in bad.output


def test_remembered_bands_are_the_bands(monkeypatch: pytest.MonkeyPatch) -> None:
    """Within ``remembering``, a band asked twice (equal contents, equal parameters) is
    computed once and is the same band as without it; changing the returned arrays does
    not change what is kept; a Generator seed is never kept; ``forget`` drops them."""
    from dynrl_cli.analysis import bootstrap

    rng = np.random.default_rng(3)
    x = rng.normal(size=(7, 400))
    want = bootstrap.curve_band(x, 9, 200, 0.9, 5)
    calls = []
    inner = bootstrap._curve_band
    monkeypatch.setattr(bootstrap, "_curve_band", lambda *a: calls.append(1) or inner(*a))
    with bootstrap.remembering():
        first = bootstrap.curve_band(x, 9, 200, 0.9, 5)
        first[1][:] = 0.0  # the caller's copy
        again = bootstrap.curve_band(x.copy(), 9, 200, 0.9, 5)
        assert len(calls) == 1
        for a, b in zip(want, again, strict=True):
            assert np.array_equal(a, b)
        assert not np.array_equal(first[1], want[1])
        bootstrap.curve_band(x, 9, 200, 0.9, 6)  # another seed: computed
        bootstrap.curve_band(x, 9, 200, 0.9, np.random.default_rng(5))
        bootstrap.curve_band(x, 9, 200, 0.9, np.random.default_rng(5))
        assert len(calls) == 4
        bootstrap.forget()
        bootstrap.curve_band(x, 9, 200, 0.9, 5)
        assert len(calls) == 5
    bootstrap.curve_band(x, 9, 200, 0.9, 5)  # outside: nothing kept
    assert len(calls) == 6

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


def test_a_large_table_is_drawn_without_numba_or_pymunk_and_with_the_same_numbers(tmp_path: Path) -> None:
    """From 50 runs the geometry and rollouts are asked in a child process: the drawing
    process never loads numba or Pymunk, and the tables equal those computed in-process."""
    import subprocess
    import sys

    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.pipeline import CHILD_MIN_RUNS, plot_all
    from dynrl_cli.cli.plot import write_csv

    d = tmp_path / "r"
    n = write_synthetic(d, seeds=13, starts=(20,), episodes=80, duration=10, nochange=True)
    assert n == 52 >= CHILD_MIN_RUNS
    code = ("import sys\nfrom dynrl_cli.cli import main\n"
            f"sys.argv = ['dynrl', 'plot', {str(d)!r}, '--out', {str(tmp_path / 'f')!r}, '--dpi', '20',"
            " '-p', 'metric.n_boot=50', '-p', 'metric.band_boot=20']\n"
            "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
            "print(sorted(m for m in ('numba', 'pymunk', 'pandas') if m in sys.modules))\n")
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert got.returncode == 0, got.stderr
    assert got.stdout.strip().splitlines()[-1] == "[]"
    res = report.load_results(d)
    mp, cp = report.parse_params(["metric.n_boot=50", "metric.band_boot=20"], report.MetricParams(),
                                 ClassifyParams())
    t = plot_all(res, mp, cp, False, lambda name, fig: None, [], child=False)
    for name, rows in (("summary.csv", t.summary), ("paired.csv", t.paired), ("classification.csv",
                                                                            t.classification)):
        write_csv(rows, tmp_path / name)
        assert (tmp_path / name).read_bytes() == (tmp_path / "f" / name).read_bytes(), name


@pytest.fixture(scope="module")
def drawn(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[str], object]:
    """A small table, and its figures and tables drawn in one process: (folder, figure
    folder, files in order, tables)."""
    from dynrl_cli.analysis import pipeline, report

    root = tmp_path_factory.mktemp("drawn")
    d = root / "r"
    write_synthetic(d, seeds=4, starts=(20,), episodes=60, duration=10, nochange=True)
    mp, cp = _small_params()
    here = root / "here"
    here.mkdir()
    plain = pipeline.Saver(here, "png", 40)
    t = pipeline.plot_all(report.load_results(d), mp, cp, False, plain, [], child=False)  # type: ignore[arg-type]
    assert len(plain.written) >= 8
    return d, here, plain.written, t


def _small_params() -> tuple[object, object]:
    from dynrl_cli.analysis import report
    from dynrl_cli.analysis.classify import ClassifyParams

    return report.parse_params(["metric.n_boot=30", "metric.band_boot=20"], report.MetricParams(),
                               ClassifyParams())


def test_figures_drawn_by_the_helper_are_the_same_bytes(drawn: tuple[Path, Path, list[str], object],
                                                        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the helper processes, every figure is written once, listed in drawing order,
    the same bytes as drawn in one process, and the drawing helper drew some of them; the
    tables are the same."""
    from dynrl_cli.analysis import facts, pipeline, report
    from dynrl_cli.analysis.helper import Helper

    d, here, written, t1 = drawn
    mp, cp = _small_params()
    res = report.load_results(d)
    monkeypatch.setattr(pipeline, "CHILD_MIN_RUNS", 1)
    # a fresh process's memo: with the in-process plot's answers still in it, the drawing
    # process would draw every figure while it waits for the answering process
    facts.forget()
    helped = pipeline.Saver(tmp_path, "png", 40)
    h = Helper.start(res, mp, cp, False, tmp_path, "png", 40)  # type: ignore[arg-type]
    t2 = pipeline.plot_all(res, mp, cp, False, helped, [], child=True, helper=h)  # type: ignore[arg-type]
    assert helped.written == written
    assert h.failure is None and h.drawn >= 1 and not h.alive, repr(h.failure)
    for name in written:
        assert (here / name).read_bytes() == (tmp_path / name).read_bytes(), name
    for what in ("summary", "paired", "classification"):
        assert str(getattr(t1, what)) == str(getattr(t2, what)), what


def test_a_helper_that_dies_leaves_its_figures_to_the_drawing_process(
        drawn: tuple[Path, Path, list[str], object], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The drawing helper is killed before it draws: every figure is still written, drawn
    here, the same bytes."""
    from dynrl_cli.analysis import pipeline, report
    from dynrl_cli.analysis.helper import Helper

    d, here, written, _ = drawn
    mp, cp = _small_params()
    res = report.load_results(d)
    monkeypatch.setattr(pipeline, "CHILD_MIN_RUNS", 1)
    h = Helper.start(res, mp, cp, False, tmp_path, "png", 40)  # type: ignore[arg-type]
    h.open()
    assert h._pool is not None
    h._pool.submit(int).result()  # its process is up
    for proc in list(h._pool._processes.values()):  # type: ignore[attr-defined]
        proc.kill()
    saver = pipeline.Saver(tmp_path, "png", 40)
    pipeline.plot_all(res, mp, cp, False, saver, [], child=True, helper=h)  # type: ignore[arg-type]
    assert saver.written == written and h.drawn == 0
    for name in written:
        assert (here / name).read_bytes() == (tmp_path / name).read_bytes(), name


def test_the_helpers_write_error_is_raised_as_it_is(drawn: tuple[Path, Path, list[str], object], tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure the drawing helper cannot write (its folder is gone) raises that
    ``OSError`` in the drawing process."""
    from dynrl_cli.analysis import pipeline, report
    from dynrl_cli.analysis.helper import Helper

    d = drawn[0]
    mp, cp = _small_params()
    res = report.load_results(d)
    monkeypatch.setattr(pipeline, "CHILD_MIN_RUNS", 1)
    h = Helper.start(res, mp, cp, False, tmp_path / "missing", "png", 40)  # type: ignore[arg-type]
    with pytest.raises(OSError):
        pipeline.plot_all(res, mp, cp, False, pipeline.Saver(tmp_path, "png", 40), [], child=True,  # type: ignore[arg-type]
                          helper=h)
    assert not h.alive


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


def test_prefilled_bands_are_the_ones_the_figures_draw(syn: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The bands computed while the child answers are exactly bands the figures then ask
    for (each prefilled band is found, not computed again), and ``stop`` ends it."""
    from dynrl_cli.analysis import bootstrap, figures, report
    from dynrl_cli.analysis.classification import classify_groups
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.groups import build_groups
    from dynrl_cli.analysis.pipeline import parts, prefill_bands

    res = report.load_results(syn)
    mp, cp = report.parse_params(["metric.band_boot=50"], report.MetricParams(), ClassifyParams())
    part = parts(build_groups(res, []))[0]
    assert prefill_bands(part, mp, lambda: True) == 0
    computed: list[bytes] = []
    inner = bootstrap._curve_band
    monkeypatch.setattr(bootstrap, "_curve_band",
                        lambda c, *a: computed.append(c.tobytes()) or inner(c, *a))
    with bootstrap.remembering():
        n = prefill_bands(part, mp, lambda: False)
        detecting = sum(g.detector != "none" for g in part)
        assert n == len(part) + 2 * detecting == len(computed)
        prefilled = set(computed)
        computed.clear()
        asked: list[bytes] = []
        outer = bootstrap.curve_band
        monkeypatch.setattr(bootstrap, "curve_band", lambda c, *a, **k: asked.append(
            np.ascontiguousarray(c, dtype=np.float64).tobytes()) or outer(c, *a, **k))
        monkeypatch.setattr(figures.M, "curve_band", bootstrap.curve_band)
        typed = classify_groups(part, cp, res, [], only=part)
        for _name, fig in figures.build_figures(res, part, typed, mp, cp, False, varying=[],
                                                paper=figures.paper_only(part), fig1=False):
            del fig
    assert prefilled <= set(asked)  # every prefilled band was asked for ...
    assert not prefilled & set(computed)  # ... and found, not computed again

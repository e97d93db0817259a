"""`dynrl plot` through Typer's CliRunner on a tiny results folder, and its error cases."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import PLOT_DURATION, PLOT_EPISODES, PLOT_START, TEST_DPI
from typer.testing import CliRunner, Result

from dynrl_cli.analysis import report
from dynrl_cli.cli import app

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()
START, DURATION, EPISODES = PLOT_START, PLOT_DURATION, PLOT_EPISODES
#: The legend entry of the closure markers.
CLOSURE = "closure (first episode the path is longer)"


@pytest.fixture(scope="module")
def results(plot_results: Path) -> Path:
    return plot_results


@pytest.fixture(scope="module")
def plotted(results: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("figures")
    res = runner.invoke(app, ["plot", str(results), "--out", str(out), "--dpi", TEST_DPI])
    assert res.exit_code == 0, res.output
    return out, res.stdout


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_plot_writes_every_figure_and_table(plotted: tuple[Path, str]) -> None:
    figdir, _ = plotted
    names = {p.name for p in figdir.iterdir()}
    expected = {"fig1_layout.png", "fig2_steps_ql.png", "fig3_steps_pd.png", "fig4_detections_pd.png",
                "entropy_ql.png", "entropy_pd.png", "policy_pd_start10.png", "policy_ql_start10.png",
                "policy_pd_nochange.png", "fig5_paired_pd_ql.png", "summary.csv", "paired.csv",
                "classification.csv"}
    assert expected <= names
    for n in expected - {"summary.csv", "paired.csv", "classification.csv"}:
        assert png_size(figdir / n)[0] > 0, n
    # --dpi: fig. 2 is 7.5 x 4.5 inches
    assert png_size(figdir / "fig2_steps_ql.png") == (7.5 * int(TEST_DPI), 4.5 * int(TEST_DPI))


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels of a PNG file (its IHDR chunk)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_summary_matches_the_runs(results: Path, plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    rows = {(r["method"], r["change_kind"]): r for r in read_csv(figdir / "summary.csv")}
    assert set(rows) == {("PD", "extend"), ("QL", "extend"), ("PD", "none")}
    table = pa.concat_tables([pq.read_table(p) for p in sorted((results / "runs").glob("*.parquet"))])
    cols = {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}
    for (method, kind), r in rows.items():
        sel = (cols["method"] == method) & (cols["change_kind"] == kind)
        # fewer than 100 episodes before the change: the window is cut to episodes 0..9
        before = sel & (cols["episode"] < START)
        assert float(r["steps_before"]) == pytest.approx(cols["steps"][before].mean(), rel=1e-5)
        assert float(r["steps_before_lo"]) <= float(r["steps_before"]) <= float(r["steps_before_hi"])
        false_until = START if kind == "extend" else EPISODES
        fd = cols["detections"][sel & (cols["episode"] < false_until)].sum() / 2
        assert float(r["false_detections"]) == pytest.approx(fd)
        assert float(r["truncated"]) == pytest.approx(cols["truncated"][sel].sum() / 2)
        assert int(r["truncated_total"]) == int(cols["truncated"][sel].sum())
        assert int(r["runs"]) == 2 and int(r["smooth"]) == 25
        if kind == "extend":
            peak = float(r["peak"])
            assert float(r["peak_lo"]) <= peak <= float(r["peak_hi"])
            assert peak <= cols["steps"][sel & (cols["episode"] >= START)].max()
        else:
            assert r["peak"] == "" and r["recovery"] == ""
    assert "false detections" in out and "steps before" in out


def test_classification_has_a_type_per_group(plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    rows = read_csv(figdir / "classification.csv")
    assert len(rows) == 3
    for r in rows:
        assert re.fullmatch(r"\(b\)|\(a\)\([12]\)\((i|ii|iii)\)", r["type"].split(" ")[0]), r["type"]
        # PD has runs without change; QL has none, so its phases come from before its change
        want = "no-change runs" if r["method"] == "PD" else f"pre-change part of change at {START}"
        assert r["phase_reference"] == want
        assert r["influence"] in {"a", "b"}
        # default snapshots are too sparse for the entropy over all states: the visited mean, labelled
        assert r["entropy_basis"] == "visited" and r["type_visited"] == r["type"].split(" ")[0]
        if r["change_kind"] == "none":
            assert r["type"].endswith("(control: no change)")
    assert "classification" in out and "entropy over" in out and "visited states" in out  # a table column


def test_options_format_out_smooth(results: Path, tmp_path: Path) -> None:
    figdir = tmp_path / "svg"
    res = runner.invoke(app, ["plot", str(results), "--out", str(figdir), "--format", "svg", "--smooth", "3",
                              "--dpi", TEST_DPI, "--log-y", "--param", "metric.n_boot=200",
                              "--param", "classify.smooth=4"])
    assert res.exit_code == 0, res.output
    assert (figdir / "fig3_steps_pd.svg").read_text().lstrip().startswith("<?xml")
    rows = read_csv(figdir / "summary.csv")
    assert {r["smooth"] for r in rows} == {"3"}


def test_log_y_and_axes_from_the_library(results: Path) -> None:
    from dynrl_cli.analysis import figures, report

    res = report.load_results(results)
    groups = [g for g in report.build_groups(res) if g.method == "QL"]
    fig = figures.figure_steps(res, groups, report.MetricParams(band_boot=50), True, [])
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    labels = ax.get_legend_handles_labels()[1]
    assert labels[:1] == ["change at 10"] and "optimal before" in labels and "optimal after" in labels


def test_plot_functions_draw_on_a_given_axes() -> None:
    from matplotlib.figure import Figure

    from dynrl_cli.analysis.figures import Curve, plot_curves, plot_layout
    from dynrl_cli.world.layout import load_layout

    ax = Figure().add_subplot()
    out = plot_curves([Curve("a", np.arange(5), np.arange(5.0), window=(1, 3))], ax, log_y=True)
    assert out is ax and ax.get_yscale() == "log"
    ax2 = Figure().add_subplot()
    lay = load_layout(REPO / "configs" / "layouts" / "paper.yaml")
    assert plot_layout(lay, ax2, progress=1.0, ghost_progress=0.0,
                       trajectories=[("t", np.array([[450.0, 50.0], [450.0, 75.0]]))]) is ax2


def _assert_one_line_error(res: Result, needle: str) -> None:
    assert res.exit_code == 1
    err = res.stderr
    assert "Traceback" not in err and "Traceback" not in res.stdout
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], err


def test_missing_folder(tmp_path: Path) -> None:
    _assert_one_line_error(runner.invoke(app, ["plot", str(tmp_path / "nope")]), "not found")


def test_empty_folder(tmp_path: Path) -> None:
    _assert_one_line_error(runner.invoke(app, ["plot", str(tmp_path)]), "no results")
    (tmp_path / "runs").mkdir()
    _assert_one_line_error(runner.invoke(app, ["plot", str(tmp_path)]), "no results")


def test_wrong_columns(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    pq.write_table(pa.table({"run_key": ["x"], "episode": [0], "steps": [3]}), tmp_path / "runs" / "x.parquet")
    _assert_one_line_error(runner.invoke(app, ["plot", str(tmp_path)]), "lack column(s) method")


def test_not_parquet(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "x.parquet").write_text("not parquet")
    _assert_one_line_error(runner.invoke(app, ["plot", str(tmp_path)]), "cannot read")


def test_bad_param(results: Path) -> None:
    _assert_one_line_error(runner.invoke(app, ["plot", str(results), "--param", "metric.nope=1"]), "unknown")
    _assert_one_line_error(runner.invoke(app, ["plot", str(results), "--param", "metric.tol=abc"]), "float")
    _assert_one_line_error(runner.invoke(app, ["plot", str(results), "--param", "classify.smooth=0"]), "smooth")


def test_help_has_an_example() -> None:
    res = runner.invoke(app, ["plot", "--help"])
    assert res.exit_code == 0 and "Example" in res.stdout and "dynrl plot" in res.stdout


def test_paper_case_keeps_its_file_names_and_scores_detections(plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    names = {p.name for p in figdir.iterdir()}
    assert "ranking.csv" in names
    # only QL and PD-macd with one kind of change: no per-detector figures
    assert not {n for n in names if n.startswith(("steps_", "detections_", "compare_"))}
    rows = {(r["method"], r["change_kind"]): r for r in read_csv(figdir / "summary.csv")}
    assert {k: r["detector"] for k, r in rows.items()} == {
        ("PD", "extend"): "macd", ("QL", "extend"): "none", ("PD", "none"): "macd"}
    pd, ql = rows[("PD", "extend")], rows[("QL", "extend")]
    assert pd["delay_source"] == "events" and int(pd["window_end"]) == EPISODES
    assert float(ql["recall"]) == 0.0 and ql["precision"] == ""
    assert float(pd["false_alarm_rate"]) == pytest.approx(float(pd["false_detections"]) * 1000 / START)
    for r in rows.values():
        if r["precision"]:
            assert 0.0 <= float(r["precision"]) <= 1.0
    ranking = read_csv(figdir / "ranking.csv")
    assert {r["detector"] for r in ranking} == {"macd", "none"}
    assert all(r["change_kind"] == "extend" for r in ranking)
    assert "ranking per change" in out


def _cols(results: Path) -> dict[str, np.ndarray]:
    table = pa.concat_tables([pq.read_table(p) for p in sorted((results / "runs").glob("*.parquet"))])
    return {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}


def test_warns_about_intervals_from_fewer_than_5_runs(results: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["plot", str(results), "--out", str(tmp_path / "f"), "--dpi", TEST_DPI])
    assert res.exit_code == 0, res.output
    assert "warning:" in res.stderr and "fewer than 5 runs (down to 2)" in res.stderr


def _per_run(cols: dict[str, np.ndarray], method: str, kind: str) -> dict[int, np.ndarray]:
    out = {}
    for seed in (0, 1):
        sel = (cols["method"] == method) & (cols["change_kind"] == kind) & (cols["seed"] == seed)
        out[seed] = cols["steps"][sel][np.argsort(cols["episode"][sel])].astype(float)
    return out


def test_area_and_recovery_use_references_common_to_both_methods(results: Path,
                                                                  plotted: tuple[Path, str]) -> None:
    from dynrl_cli.analysis.reference import change_reference
    from dynrl_cli.world.layout import load_layout

    figdir, _ = plotted
    rows = {(r["method"], r["change_kind"]): r for r in read_csv(figdir / "summary.csv")}
    ref = change_reference(load_layout(REPO / "configs" / "layouts" / "paper.yaml"), "extend", START, DURATION,
                           500, 25.0, 25.0, EPISODES)
    opt = np.where(np.arange(EPISODES) >= ref.closure, ref.after, ref.before)
    cols = _cols(results)
    for method in ("QL", "PD"):
        runs = _per_run(cols, method, "extend")
        want = np.mean([np.clip(s[START:] - opt[START:], 0, None).sum() for s in runs.values()])
        r = rows[(method, "extend")]
        assert float(r["area"]) == pytest.approx(want, rel=1e-5)
        assert float(r["optimal_after"]) == pytest.approx(ref.after, rel=1e-5)
    # one recovery level per change, whatever the method
    assert rows[("QL", "extend")]["recovery_reference"] == rows[("PD", "extend")]["recovery_reference"] != ""
    assert rows[("PD", "extend")]["recovery_basis"] == "no-change final level x rho"
    # against the same seed's run without change: PD has one, QL has none
    pd_ch, pd_none = _per_run(cols, "PD", "extend"), _per_run(cols, "PD", "none")
    want = np.mean([(pd_ch[s][START:] - pd_none[s][START:]).sum() for s in (0, 1)])
    assert float(rows[("PD", "extend")]["area_vs_control"]) == pytest.approx(want, rel=1e-5)
    assert rows[("QL", "extend")]["area_vs_control"] == "" and rows[("QL", "extend")]["control_runs"] == "0"


def test_paired_differences_with_intervals_and_their_number(plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    summary = {(r["method"], r["change_kind"]): r for r in read_csv(figdir / "summary.csv")}
    rows = {r["metric"]: r for r in read_csv(figdir / "paired.csv")}
    assert set(rows) >= {"area", "final_level", "peak", "recovery"}
    area = rows["area"]
    assert (area["method"], area["baseline"], area["change_start"], area["pairs"]) == ("PD", "QL", str(START), "2")
    assert float(area["diff"]) == pytest.approx(float(summary[("PD", "extend")]["area"])
                                                - float(summary[("QL", "extend")]["area"]), rel=1e-4, abs=1e-6)
    finite = [r for r in rows.values() if r["p"] not in ("", "nan")]
    assert {r["comparisons"] for r in rows.values()} == {str(len(finite))}
    for r in finite:
        assert float(r["p"]) <= float(r["p_holm"]) <= 1.0
    # printed as a table: a row per comparison (who, change, metric, difference [interval], ...)
    assert re.search(rf"^ ?PD - QL +extend {START} +area ", out, flags=re.M), out
    assert "comparisons in paired.csv" in out


def _library(results: Path) -> tuple[Any, list[Any]]:
    from dynrl_cli.analysis import report

    res = report.load_results(results)
    return res, report.build_groups(res)


def test_paired_figure_draws_the_difference_by_seed(results: Path) -> None:
    from dynrl_cli.analysis import figures
    from dynrl_cli.analysis.paired import paired_curves
    from dynrl_cli.analysis.report import MetricParams

    res, groups = _library(results)
    p = MetricParams(band_boot=50)
    data = paired_curves(res, [g for g in groups if g.method == "QL"], [g for g in groups if g.method == "PD"], p)
    assert len(data) == 1 and data[0].area.shape == (2,)
    fig = figures.figure_paired(data, "PD - QL", p, [], groups)
    left, right = fig.axes
    assert left.get_ylabel() == "PD - QL steps per episode"
    assert left.get_legend_handles_labels()[1] == [f"change at {START} (2 seeds)", CLOSURE]
    # the difference curve drawn is the smoothed mean of PD - QL by seed
    line = left.get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), data[0].mean)
    assert [t.get_text() for t in right.get_xticklabels()] == [f"start {START}"]
    dots = right.get_lines()[0]
    np.testing.assert_allclose(dots.get_ydata(), data[0].area)


def test_fig4_has_the_control_binned_rates_and_a_cumulative_axis(results: Path) -> None:
    from dynrl_cli.analysis import figures
    from dynrl_cli.analysis.report import MetricParams

    res, groups = _library(results)
    pd_groups = [g for g in groups if g.method == "PD"]
    fig = figures.figure_detections(pd_groups, MetricParams(band_boot=50), [], res=res)
    top, bottom = fig.axes
    # a linear axis of detections per run in bins of 25 episodes, drawn as steps
    assert top.get_yscale() == "linear"
    assert top.get_legend_handles_labels()[1] == [f"change at {START}", "no change", CLOSURE]
    line = top.get_lines()[0]
    assert line.get_drawstyle() == "steps-post"
    g = pd_groups[0]
    edges = list(range(0, g.episodes, figures.DETECTION_BIN))
    bins = np.array([g.detections[:, e:e + figures.DETECTION_BIN].sum(axis=1).mean() for e in edges])
    np.testing.assert_allclose(line.get_xdata(), [*edges, g.episodes])
    np.testing.assert_allclose(line.get_ydata()[:-1], bins)
    assert bottom.get_ylabel() == "cumulative detections per run"
    cum = bottom.get_lines()[0].get_ydata()
    assert np.all(np.diff(cum) >= 0)
    np.testing.assert_allclose(cum[-1], pd_groups[0].detections.sum(axis=1).mean())


def test_fig1_shows_greedy_and_behaviour_rollouts_and_the_margin(results: Path) -> None:
    from dynrl_cli.analysis import figures
    from dynrl_cli.analysis.rollout import fig1_data

    res, groups = _library(results)
    data = fig1_data(res, groups, 200, seed=0)
    assert [len(p.rollouts) for p in data.panels] == [2, 2]
    assert [r.policy for r in data.panels[1].rollouts] == ["greedy", "behaviour"]
    # the data are computed before drawing: the same call gives the same rollouts
    again = fig1_data(res, groups, 200, seed=0)
    np.testing.assert_array_equal(again.panels[1].rollouts[1].xy, data.panels[1].rollouts[1].xy)
    fig = figures.figure_layout(res.layout, data, res.step_mm)
    for ax, panel in zip(fig.axes, data.panels, strict=True):
        labels = ax.get_legend_handles_labels()[1]
        assert any(x.startswith("greedy: ") for x in labels)
        assert any(x.startswith("behaviour (Boltzmann): ") for x in labels)
        assert f"differ by {panel.margin:.4f}" in ax.get_title()
        drawn = [ln for ln in ax.get_lines() if ln.get_label().startswith("behaviour")][0]
        np.testing.assert_allclose(drawn.get_xydata(), panel.rollouts[1].xy)


def test_the_catalogue_returns_figures_that_show_their_data(results: Path) -> None:
    """The paper's figures from data, without saving: titles, curves, labels, legends."""
    from dynrl_cli.analysis import metrics as M
    from dynrl_cli.analysis.classification import classify_groups
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.figures import build_figures

    res, groups = _library(results)
    mp, cp = report.MetricParams(n_boot=20, band_boot=10), ClassifyParams()
    figs = dict(build_figures(res, groups, classify_groups(groups, cp, res), mp, cp, False))
    assert list(figs)[:6] == ["fig1_layout", "fig2_steps_ql", "fig3_steps_pd", "fig4_detections_pd",
                              "fig5_paired_pd_ql", "entropy_pd"]
    assert {"policy_pd_start10", "policy_ql_start10", "policy_pd_nochange", "entropy_ql"} <= set(figs)
    by = {(g.method, g.kind): g for g in groups}
    for name, method, labels in (("fig2_steps_ql", "QL", [f"change at {START}"]),
                                 ("fig3_steps_pd", "PD", [f"change at {START}", "no change"])):
        (ax,) = figs[name].axes
        assert ax.get_title().startswith(f"{method}: steps to the goal")
        assert ax.get_ylabel() == "steps per episode" and ax.get_xlabel() == "episode"
        assert ax.get_legend_handles_labels()[1] == [*labels, "optimal before", "optimal after", CLOSURE]
        mean = ax.get_lines()[0].get_ydata()  # the first curve: the smoothed mean of its runs
        np.testing.assert_allclose(mean, M.smooth(by[(method, "extend")].steps, mp.smooth).mean(0))
        assert len(ax.collections) >= len(labels)  # a band per curve
    top, bottom = figs["fig4_detections_pd"].axes
    assert top.get_title().startswith("PD: detections of a change") and top.get_yscale() == "linear"
    left, right = figs["fig5_paired_pd_ql"].axes
    assert left.get_title() == "PD - QL, paired by seed"
    assert [t.get_text() for t in right.get_xticklabels()] == [f"start {START}"]
    top, bottom = figs["entropy_pd"].axes
    assert "entropy and classification" in top.get_title()
    assert any(lab.startswith("no change: phase reference") for lab in top.get_legend_handles_labels()[1])
    pol = figs["policy_pd_start10"]
    panels = [ax for ax in pol.axes if ax.get_title().startswith("after episode")]
    assert len(panels) >= 2 and all("greedy actions (seed 0)" in ax.get_title() for ax in panels)
    fig1 = figs["fig1_layout"]
    assert "room 'paper'" in fig1.get_suptitle() and len(fig1.axes) == 2

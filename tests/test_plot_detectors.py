"""`dynrl plot` on a tiny sweep over detectors and change kinds: the detection scores
against the ground truth, the ranking, the per-detector figures, and older tables
(without the `detector` column or the detection log)."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import PAPER_LAYOUT, TEST_DPI
from typer.testing import CliRunner

from dynrl_cli.analysis import report
from dynrl_cli.cli import app

runner = CliRunner()
START, DURATION, EPISODES = 3, 2, 6
VARIANTS = {"none": {"agent.method": "QL"},
            "macd": {"agent.method": "PD", "detector.kind": "macd"},
            "oracle": {"agent.method": "PD", "detector.kind": "oracle"}}
KINDS = ["extend", "goal"]
FAST = ["--param", "metric.n_boot=50", "--param", "metric.band_boot=20"]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 detectors (QL, PD-macd, oracle) x 2 change kinds, 2 seeds of 6 episodes."""
    d = tmp_path_factory.mktemp("detectors")
    base = {"name": "tinybase", "episodes": EPISODES, "seeds": [0, 1], "max_steps": 2000,
            "agent": {"method": "PD"},
            "change": {"start_episode": START, "duration_episodes": DURATION},
            "world": {"layout": str(PAPER_LAYOUT)}}
    (d / "base.yaml").write_text(yaml.safe_dump(base))
    (d / "sweep.yaml").write_text(yaml.safe_dump(
        {"base": "base.yaml", "variants": VARIANTS, "grid": {"change.kind": KINDS}}, sort_keys=False))
    res = runner.invoke(app, ["sweep", "--config", str(d / "sweep.yaml"), "--out", str(d / "out"),
                              "--workers", "1", "--quiet"])
    assert res.exit_code == 0, res.output
    return d / "out"


@pytest.fixture(scope="module")
def plotted(sweep_dir: Path) -> tuple[Path, str]:
    res = runner.invoke(app, ["plot", str(sweep_dir), *FAST, "--dpi", TEST_DPI])
    assert res.exit_code == 0, res.output
    return sweep_dir / "figures", res.stdout


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_the_table_names_each_runs_detector(sweep_dir: Path) -> None:
    table = pq.read_table(next((sweep_dir / "runs").glob("*.parquet")))
    assert "detector" in table.column_names
    res = report.load_results(sweep_dir)
    assert "variant" not in res.extras  # it only names the detector: no extra split
    groups = report.build_groups(res)
    assert {(g.method, g.detector, g.kind) for g in groups} == {
        (m, det, k) for (m, det) in (("QL", "none"), ("PD", "macd"), ("PD", "oracle")) for k in KINDS}


def test_plot_writes_the_per_detector_figures(plotted: tuple[Path, str]) -> None:
    figdir, _ = plotted
    names = {p.name for p in figdir.iterdir()}
    expected = {"fig1_layout.png", "fig2_steps_ql.png", "fig3_steps_pd.png", "fig4_detections_pd.png",
                "summary.csv", "ranking.csv", "classification.csv"}
    for kind in KINDS:
        expected |= {f"compare_{kind}_{START}.png", f"steps_none_{kind}.png", f"entropy_none_{kind}.png"}
        for det in ("macd", "oracle"):
            expected |= {f"steps_{det}_{kind}.png", f"detections_{det}_{kind}.png",
                         f"entropy_{det}_{kind}.png", f"policy_{det}_{kind}_start{START}.png"}
    assert expected <= names
    assert "detections_none_extend.png" not in names  # QL detects nothing
    for n in expected:
        if n.endswith(".png"):
            assert (figdir / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", n


def test_scores_against_the_ground_truth(sweep_dir: Path, plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    rows = {(r["detector"], r["change_kind"]): r for r in read_csv(figdir / "summary.csv")}
    assert set(rows) == {(det, k) for det in VARIANTS for k in KINDS}
    res = report.load_results(sweep_dir)
    for kind in KINDS:
        # the oracle resets exactly the affected states at t_ES: perfect scores
        o = rows[("oracle", kind)]
        assert float(o["precision"]) == float(o["recall"]) == float(o["f1"]) == 1.0
        assert float(o["detection_delay"]) == 0.0 and int(o["detected_runs"]) == 2
        assert float(o["false_alarm_rate"]) == 0.0
        assert o["delay_source"] == "events"
        assert int(o["affected_states"]) == int(res.affected(kind).sum()) > 0
        assert int(o["window_end"]) == EPISODES  # the window reaches past the last episode
        q = rows[("none", kind)]
        assert q["precision"] == "" and float(q["recall"]) == 0.0 and float(q["f1"]) == 0.0
        assert q["detection_delay"] == "" and int(q["detected_runs"]) == 0
    assert res.affected("goal").sum() != res.affected("extend").sum()  # goal_after is used
    assert "precision" in out and "false alarms / 1000 ep." in out


def test_ranking_per_change(plotted: tuple[Path, str]) -> None:
    figdir, out = plotted
    rows = read_csv(figdir / "ranking.csv")
    assert len(rows) == len(VARIANTS) * len(KINDS)
    for kind in KINDS:
        block = [r for r in rows if r["change_kind"] == kind]
        assert {r["detector"] for r in block} == set(VARIANTS)
        by = {r["detector"]: r for r in block}
        assert by["oracle"]["f1_rank"] == "1"
        assert float(by["none"]["f1_rank"]) >= 2
        for r in block:
            assert float(r["recovery_rank"]) >= 1 and float(r["area_rank"]) >= 1
    assert "ranking per change" in out


def _strip_to_old_format(src: Path, dst: Path) -> None:
    """A results folder as written before the `detector` column and the detection log."""
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("figures"))
    for f in (dst / "runs").glob("*.parquet"):
        pq.write_table(pq.read_table(f).drop(["detector"]), f)
    for f in (dst / "snapshots").glob("*.npz"):
        with np.load(f) as z:
            keep = {k: z[k] for k in ("episodes", "q", "detections")}
        np.savez_compressed(f, **keep)


def test_old_tables_without_detector_column_or_log(sweep_dir: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    _strip_to_old_format(sweep_dir, old)
    res = report.load_results(old)
    assert "variant" not in res.extras
    groups = report.build_groups(res)
    assert {g.detector for g in groups} == set(VARIANTS)  # from the saved sweep's variants
    notes: list[str] = []
    rows = {(r["detector"], r["change_kind"]): r
            for r in report.summarize(res, groups, report.MetricParams(n_boot=20), notes)}
    o = rows[("oracle", "extend")]
    assert o["delay_source"] == "snapshots" and o["detection_delay"] == 0.0
    assert math.isnan(o["precision"]) and math.isnan(o["recall"])
    assert any("no detection log" in n for n in notes)


def test_a_sweep_over_layouts_scores_each_against_its_own_room(tmp_path: Path) -> None:
    # as configs/study/study.yaml: a variant names another layout, relative to the base config
    (tmp_path / "layouts").mkdir()
    for name in ("paper.yaml", "low_wall.yaml"):
        shutil.copy(PAPER_LAYOUT.parent / name, tmp_path / "layouts" / name)
    base = {"name": "b", "episodes": 4, "seeds": [0], "max_steps": 1500, "agent": {"method": "PD"},
            "detector": {"kind": "oracle"}, "change": {"start_episode": 2, "duration_episodes": 1},
            "world": {"layout": "layouts/paper.yaml"}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(
        {"base": "base.yaml", "variants": {"paper": {}, "low": {"world.layout": "layouts/low_wall.yaml"}}}))
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", "--config", str(tmp_path / "sweep.yaml"), "--out", str(out),
                              "--workers", "1", "--quiet"])
    assert res.exit_code == 0, res.output
    r = report.load_results(out)
    assert "variant" in r.extras  # same detector: the variant is what differs
    assert {p.name for p in r.run_layout.values()} == {"low_wall.yaml"}
    groups = {dict(g.extras)["variant"]: g for g in report.build_groups(r)}
    assert groups["paper"].layout_path is None and groups["low"].layout_path is not None
    rows = {row["variant"]: row for row in report.summarize(r, list(groups.values()),
                                                           report.MetricParams(n_boot=20))}
    for v, g in groups.items():
        assert rows[v]["affected_states"] == int(r.affected("extend", g.layout_path).sum())
        assert rows[v]["precision"] == rows[v]["recall"] == 1.0  # the oracle of its own room
    assert rows["paper"]["affected_states"] != rows["low"]["affected_states"]
    # fig. 1 follows one group and draws that group's own room, with its optimum
    from dynrl_cli.analysis.rollout import fig1_data

    for g in groups.values():
        data = fig1_data(r, [g], 50)
        assert data.layout_path == (g.layout_path or r.layout_path)
        lb, la = r.optimal_lengths("extend", g.layout_path)
        assert [pn.length_mm for pn in data.panels] == [lb, la]
    assert r.optimal_lengths("extend", groups["low"].layout_path) != r.optimal_lengths("extend", None)
    # the catalogue's fig. 1 of the low-wall runs draws the low-wall room, not the default one
    from dynrl_cli.analysis.classify import ClassifyParams
    from dynrl_cli.analysis.figures import build_figures
    from dynrl_cli.world.layout import load_layout

    low = load_layout(tmp_path / "layouts" / "low_wall.yaml")
    assert low.changing_segment(1.0).tolist() != r.layout.changing_segment(1.0).tolist()
    mp = report.MetricParams(n_boot=20, band_boot=10)
    name, fig = next(build_figures(r, [groups["low"]], [], mp, ClassifyParams(), False, paper=False))
    assert name == "fig1_layout" and "room 'low_wall'" in fig.get_suptitle()
    for ax, progress in zip(fig.axes, (0.0, 1.0), strict=True):
        wall = [ln for ln in ax.get_lines() if ln.get_label().startswith("changing wall")][0]
        c = low.changing_segment(progress)
        np.testing.assert_allclose(wall.get_xydata(), [[c[0], c[1]], [c[2], c[3]]])


def test_policy_map_draws_the_goal_area_in_effect() -> None:
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from dynrl_cli.analysis.figures import plot_policy
    from dynrl_cli.world.layout import load_layout

    lay = load_layout(PAPER_LAYOUT)
    assert lay.goal_after is not None
    q, counts = np.zeros((lay.n_states, 8)), np.zeros(lay.n_states)

    def goal_corner(moved: bool) -> tuple[float, float]:
        ax = Figure().subplots()
        plot_policy(lay, q, counts, ax, goal_moved=moved)
        (patch,) = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_label() == "goal area"]
        return patch.get_xy()

    assert goal_corner(False) == (lay.goal.x_min, lay.goal.y_min)
    assert goal_corner(True) == (lay.goal_after.x_min, lay.goal_after.y_min)

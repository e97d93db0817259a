"""`dynrl bench`: the engine and the reference loop on one workload, side by side."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from dynrl_cli.cli import app

runner = CliRunner()


def test_bench_json_pairs_and_agreement() -> None:
    out = runner.invoke(app, ["bench", "--runs", "3", "--episodes", "2", "--repeat", "3", "--json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert len(d["ratios"]) == 3
    assert d["ratio"] == sorted(d["ratios"])[1]  # the median pair is the one reported
    assert d["ratio"] == d["engine_steps_per_s"] / d["reference_steps_per_s"]
    # both loops are seeded alike: the same work, mostly the very same episodes
    assert d["engine_steps"] > 0 and d["reference_steps"] > 0
    assert d["identical_runs"] >= 2
    assert abs(d["engine_mean_steps"] - d["reference_mean_steps"]) < 0.1 * d["engine_mean_steps"]


def test_bench_text_output_names_the_ratio() -> None:
    out = runner.invoke(app, ["bench", "--runs", "2", "--episodes", "2", "--repeat", "2"])
    assert out.exit_code == 0, out.output
    assert "ratio" in out.stdout and "median of 2 pairs" in out.stdout
    assert "pair 1/2" in out.output and "pair 2/2" in out.output  # progress, on stderr

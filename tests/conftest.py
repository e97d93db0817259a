"""Shared fixtures: small rooms and tiny configs written to a temporary folder, and one
tiny sweep run once per session (``ref``) that every test comparing against it shares."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pytest
import yaml
from hypothesis import settings

# Property tests draw the same examples on every run (CI stays reproducible); set
# HYPOTHESIS_PROFILE=explore to draw new ones, as when hunting for counterexamples.
settings.register_profile("default", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

REPO = Path(__file__).resolve().parents[1]
PAPER_LAYOUT = REPO / "configs" / "layouts" / "paper.yaml"


def pytest_configure(config: pytest.Config) -> None:
    """With worker processes (pytest-xdist, the default) and a cold numba cache, compile
    the engine's two kernels first, at once, one process each (about 20 s), so that the
    workers only load them; left to the tests, each worker would compile both in turn."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    import subprocess
    import sys

    from dynrl_cli.experiment import warmup

    todo = [v for v in warmup.BOTH if not warmup.cached(v)]
    if len(todo) < 2:
        return
    procs = [subprocess.Popen([sys.executable, "-c", "from dynrl_cli.experiment import warmup; "
                               f"warmup.warm_up(full=({v},))"]) for v in todo]
    for proc in procs:
        proc.wait()

CORRIDOR = {
    "name": "corridor",
    "room": {"width": 300.0, "height": 60.0},
    "grid": {"nx": 12, "ny": 1},
    "start": [30.0, 30.0],
    "goal": {"x_min": 255.0, "y_min": 0.0, "x_max": 300.0, "y_max": 60.0},
    "walls": [],
    "changing_wall": {"fixed_end": [150.0, 0.0], "free_end": [150.0, 0.0],
                      "final_free_end": [150.0, 0.0]},
}


@pytest.fixture()
def corridor_layout(tmp_path: Path) -> Path:
    p = tmp_path / "corridor.yaml"
    p.write_text(yaml.safe_dump(CORRIDOR))
    return p


@pytest.fixture()
def tiny_config(tmp_path: Path) -> Path:
    """A PD config on the paper room: 2 seeds, 12 episodes, change from episode 4."""
    cfg = {
        "name": "tiny", "episodes": 12, "seeds": [0, 1], "max_steps": 3000,
        "agent": {"method": "PD"},
        "change": {"start_episode": 4, "duration_episodes": 5},
        "world": {"layout": str(PAPER_LAYOUT)},
    }
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


#: The base config of the tiny sweeps (:func:`write_sweep`).
BASE = {
    "name": "tinybase", "episodes": 6, "seeds": [0, 1], "max_steps": 2000,
    "agent": {"method": "PD"},
    "change": {"start_episode": 3, "duration_episodes": 2},
    "world": {"layout": str(PAPER_LAYOUT)},
}
GRID = {"agent.method": ["QL", "PD"], "change.start_episode": [1, 3]}


def write_sweep(folder: Path, name: str = "tiny", base_cfg: dict[str, Any] | None = None,
                **sweep: Any) -> Path:
    """A base config and a sweep file over it in ``folder``; returns the sweep file."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.yaml").write_text(yaml.safe_dump(base_cfg or BASE))
    spec: dict[str, Any] = {"base": "base.yaml", "grid": GRID, "seeds": [0, 1, 2]}
    spec.update(sweep)
    p = folder / f"{name}.yaml"
    p.write_text(yaml.safe_dump(spec, sort_keys=False))
    return p


@pytest.fixture(scope="session")
def ref(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, pa.Table]:
    """The tiny sweep (2 x 2 points x 3 seeds), run once in this process: (sweep file, out,
    table). Read only: a test that writes makes its own folder."""
    from typer.testing import CliRunner

    from dynrl_cli.cli import app
    from dynrl_cli.experiment import store

    folder = tmp_path_factory.mktemp("ref")
    sw = write_sweep(folder)
    out = folder / "out"
    res = CliRunner().invoke(app, ["sweep", "--quiet", "--config", str(sw), "--out", str(out),
                                   "--workers", "1"])
    assert res.exit_code == 0, res.output
    return sw, out, store.read_results(out)


def _plot_run(out: Path, *sets: str) -> None:
    from typer.testing import CliRunner

    from dynrl_cli.cli import app

    args = ["run", "-c", str(REPO / "configs" / "pd.yaml"), "-o", str(out), "-q",
            "--set", f"episodes={PLOT_EPISODES}", "--set", f"change.start_episode={PLOT_START}",
            "--set", f"change.duration_episodes={PLOT_DURATION}", "--set", "seeds=[0,1]",
            "--set", "max_steps=600"]
    for s in sets:
        args += ["--set", s]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output


PLOT_START, PLOT_DURATION, PLOT_EPISODES = 10, 10, 30


@pytest.fixture(scope="session")
def plot_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """QL and PD with a change at episode 10, and PD without change, in one folder (as a
    sweep): the results the figure and table tests share (read only)."""
    import shutil

    base = tmp_path_factory.mktemp("plot")
    parts = [base / "pd", base / "ql", base / "none"]
    _plot_run(parts[0])
    _plot_run(parts[1], "agent.method=QL")
    _plot_run(parts[2], "change.kind=none")
    merged = base / "all"
    for sub in ("runs", "snapshots"):
        (merged / sub).mkdir(parents=True)
        for p in parts:
            for f in (p / sub).iterdir():
                shutil.copy(f, merged / sub / f.name)
    shutil.copy(parts[0] / "config.yaml", merged / "config.yaml")
    return merged


#: Figures of the tests are rendered at this resolution (what they assert does not need pixels).
TEST_DPI = "40"


def cli_fails(args: list[str], *phrases: str) -> str:
    """Run ``dynrl ARGS`` in-process: it exits 1 with only ``error:`` lines (no traceback),
    containing every phrase; returns the output."""
    from typer.testing import CliRunner

    from dynrl_cli.cli import app

    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("error: ") for ln in lines), res.output
    for p in phrases:
        assert p in res.output, res.output
    return res.output

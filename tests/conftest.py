"""Shared fixtures: small rooms and tiny configs written to a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
PAPER_LAYOUT = REPO / "configs" / "layouts" / "paper.yaml"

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

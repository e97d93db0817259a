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

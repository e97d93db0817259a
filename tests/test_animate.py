"""dynrl animate: a GIF whose frames show the wall where it is in each shown episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from dynrl_cli.animate import frame_episodes, pixel
from dynrl_cli.cli import app
from dynrl_cli.world.layout import load_layout

RED = np.array([0xC0, 0x39, 0x2B])  # the changing wall's colour


def _frames(path: Path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for i in range(im.n_frames):
        im.seek(i)
        out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def _reds_along(frame: np.ndarray, layout_path: Path, a: float, b: float) -> float:
    """The share of points along the part of the changing wall between progress a and b
    that are drawn in the wall's colour."""
    lay = load_layout(layout_path)
    s0, s1 = lay.changing_segment(a), lay.changing_segment(b)
    hits = []
    for t in np.linspace(0.1, 0.9, 17):
        x, y = s0[2] + t * (s1[2] - s0[2]), s0[3] + t * (s1[3] - s0[3])
        col, row = pixel(x, y, lay)
        patch = frame[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3)
        hits.append(bool((np.abs(patch - RED).sum(axis=1) < 60).any()))
    return float(np.mean(hits))


def test_gif_frames_show_the_wall_at_different_lengths(tmp_path: Path, tiny_config: Path) -> None:
    import yaml

    layout_path = Path(yaml.safe_load(tiny_config.read_text())["world"]["layout"])
    out = tmp_path / "a.gif"
    res = CliRunner().invoke(app, ["animate", str(tiny_config), "--out", str(out), "--frames", "6", "-q",
                                   "--set", "max_steps=400"])
    assert res.exit_code == 0, res.output
    frames = _frames(out)
    eps = frame_episodes(12, 4, 5, 6)
    assert len(frames) == len(eps) and eps[0] == 0 and eps[-1] == 11
    first, last = frames[0], frames[-1]
    assert first.shape == last.shape and (first != last).any()
    # the part the change adds: not drawn before the change (episode 0), drawn after it
    # (episode 11: the wall took episodes 4-8 to extend)
    assert _reds_along(first, layout_path, 0.0, 1.0) < 0.2
    assert _reds_along(last, layout_path, 0.0, 1.0) > 0.8
    # the wall's first part is drawn in both
    lay = load_layout(layout_path)
    cw = lay.changing_wall
    fixed = (cw.fixed_end[0] + 0.5 * (cw.free_end[0] - cw.fixed_end[0]),
             cw.fixed_end[1] + 0.5 * (cw.free_end[1] - cw.fixed_end[1]))
    col, row = pixel(*fixed, lay)
    for f in (first, last):
        assert (np.abs(f[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3) - RED).sum(axis=1) < 60).any()
    assert "6 frames" in res.stdout or "frames (episodes 0 to 11" in res.stdout


def test_animate_refuses_an_unknown_format(tmp_path: Path, tiny_config: Path) -> None:
    res = CliRunner().invoke(app, ["animate", str(tiny_config), "--out", str(tmp_path / "a.avi")])
    assert res.exit_code == 1 and "must end in .gif or .mp4" in res.output
    assert not (tmp_path / "a.avi").exists()

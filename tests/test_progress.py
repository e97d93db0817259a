"""Progress off a terminal: plain lines while the work runs, not one line at the end."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import yaml
from conftest import PAPER_LAYOUT

from dynrl_cli.progress import COMPILING, EpisodeProgress

DYNRL = Path(sys.executable).parent / "dynrl"
LINE = re.compile(r"^sw: ([\d,]+)/([\d,]+) episodes \(\d+%\), runs (\d+)/(\d+), [\d,]+ steps/s")


def test_sweep_with_stderr_in_a_file_writes_progress_lines_while_it_runs(tmp_path: Path) -> None:
    base = {"name": "b", "episodes": 400, "seeds": [0], "max_steps": 3000,
            "change": {"start_episode": 200, "duration_episodes": 10},
            "world": {"layout": str(PAPER_LAYOUT)}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    sw = tmp_path / "sw.yaml"
    # short runs that are not a prefix of the long ones (another alpha), so they finish
    # well before them even on an engine that makes the long ones in a second
    sw.write_text(yaml.safe_dump({"base": "base.yaml", "seeds": [0, 1, 2],
                                  "variants": {"short": {"episodes": 40, "agent.alpha": 0.2},
                                               "long": {"episodes": 20000}}}))
    log = tmp_path / "stderr.log"
    exe = [str(DYNRL)] if DYNRL.is_file() else [sys.executable, "-m", "dynrl_cli.cli"]
    cmd = [*exe, "sweep", "-c", str(sw), "-o", str(tmp_path / "out"), "-w", "1"]
    env = {**os.environ, "DYNRL_PROGRESS_EVERY": "0.1"}
    with log.open("w") as fh:
        res = subprocess.run(cmd, stderr=fh, stdout=subprocess.PIPE, text=True, env=env,
                             timeout=600)
    text = log.read_text()
    assert res.returncode == 0, text
    assert [ln for ln in text.splitlines() if not ln.startswith("warning:")][0] == "sw: 6 runs, 60,120 episodes"
    lines = [m for m in (LINE.match(ln) for ln in text.splitlines()) if m]
    assert len(lines) >= 3, text
    done = [int(m[1].replace(",", "")) for m in lines]
    assert done == sorted(done) and any(0 < d < 60120 for d in done), text  # seen mid-way
    # the three 40-episode runs finish long before the 20,000-episode ones: runs are counted
    # as they finish, so some line shows a part of the runs done
    assert any(0 < int(m[3]) < 6 for m in lines), text
    assert "sw: done, 60,120/60,120 episodes, runs 6/6" in text
    assert "\x1b[" not in text  # no terminal control codes in a file


def test_compiling_note_and_quiet() -> None:
    buf = io.StringIO()
    bar = EpisodeProgress(10, 1, label="x", stream=buf, every_s=0.05)
    bar.waiting = COMPILING
    with bar:
        assert "compiling the kernel" in bar.line()
        bar.update(100, 5, 0)
        assert "5/10 episodes" in bar.line() and "left" in bar.line()
    assert buf.getvalue().startswith("x: 1 runs, 10 episodes\nx: compiling the kernel")
    assert "x: done, 5/10 episodes" in buf.getvalue()
    quiet = io.StringIO()
    with EpisodeProgress(10, 1, quiet=True, stream=quiet) as q:
        q.update(1, 1, 1)
    assert quiet.getvalue() == "" and q.steps == 1


def test_time_left_comes_from_steps_not_episodes() -> None:
    # 100 episodes: the first 10 took 10,000 steps, the next 10 only 1,000 (the agent has
    # learnt the way). Counting episodes, 80 left would take 4x the time so far; counting
    # the recent episodes' steps at the steps/s so far, 80 x 100 steps is 8,000 of the
    # 11,000 steps done so far: about 0.73 of the time so far.
    bar = EpisodeProgress(100, 1, label="x", stream=io.StringIO())
    bar.RECENT_S = 0.05
    bar.t0 -= 10.0  # as if 10 s had passed
    bar.update(10_000, 10, 0)
    import time

    time.sleep(0.1)  # the first update is no longer recent
    bar.update(1_000, 10, 0)
    left = bar.seconds_left()
    assert left is not None
    elapsed = time.perf_counter() - bar.t0
    assert abs(left - elapsed * 8_000 / 11_000) < 0.2, (left, elapsed)
    assert "elapsed, about 0:07 left" in bar.line()


def test_line_while_workers_start() -> None:
    buf = io.StringIO()
    with EpisodeProgress(10, 4, label="x", stream=buf, every_s=60, workers=2) as bar:
        assert "starting 2 worker processes" in bar.line()
        bar.update(10, 1, 0)
        assert "starting" not in bar.line()
    assert "x: starting 2 worker processes" in buf.getvalue()

"""Interruptions as ``timeout``, a batch scheduler, the OOM killer or Ctrl-C deliver them,
to the main process only: no worker is left running, the resume hint is printed,
nothing leaks. Fault injection on real subprocesses (Linux: processes found via /proc)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import PAPER_LAYOUT
from test_sweep import write_sweep

from dynrl_cli.experiment import store

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs /proc")


def _session(sid: int) -> list[int]:
    """Pids of the live processes of session ``sid`` (zombies excluded)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[3]) == sid:
            pids.append(int(d.name))
    return pids


def _dynrl(*args: str | Path, log: Path) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "dynrl_cli.cli", *map(str, args)]
    with log.open("w") as fh:
        return subprocess.Popen(cmd, start_new_session=True, stdout=fh, stderr=subprocess.STDOUT)


def _wait_workers(proc: subprocess.Popen[bytes], n: int, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if len(_session(proc.pid)) >= n + 1:
            return
        time.sleep(0.05)
    raise AssertionError("the workers did not start")


def _gone(sid: int, timeout: float = 15) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _session(sid):
            return True
        time.sleep(0.1)
    return False


def _slow_sweep(tmp_path: Path) -> Path:
    return write_sweep(tmp_path, grid={"agent.method": ["QL", "PD"], "episodes": [40, 50]},
                       seeds=[0, 1])


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killing_the_main_process_only_leaves_no_worker(tmp_path: Path, sig: signal.Signals) -> None:
    sw = _slow_sweep(tmp_path)
    out, log = tmp_path / "out", tmp_path / "log"
    proc = _dynrl("sweep", "-c", sw, "-o", out, "-w", "2", "-q", log=log)
    try:
        _wait_workers(proc, 2)
        time.sleep(0.5)
        os.kill(proc.pid, sig)  # the main process only, not its group
        proc.wait(timeout=30)
        assert _gone(proc.pid), f"processes left: {_session(proc.pid)}"
    finally:
        for pid in _session(proc.pid):
            os.kill(pid, signal.SIGKILL)
    text = log.read_text()
    if sig == signal.SIGTERM:
        assert proc.returncode == 143, text
        assert "terminated; " in text and "run the same command to resume" in text, text
        assert "leaked" not in text and "Traceback" not in text, text
    else:
        assert proc.returncode == -signal.SIGKILL
    # what is saved is whole, and the same command finishes the sweep
    again = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", "sweep", "-c", str(sw), "-o",
                            str(out), "-w", "2", "-q"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert len(store.completed_keys(out)) == 8 and not list(out.rglob(".*.tmp"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_run_prints_the_resume_hint_on_ctrl_c_and_sigterm(tmp_path: Path, sig: signal.Signals) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"name": "slow", "episodes": 200_000, "seeds": [0, 1],
                                   "world": {"layout": str(PAPER_LAYOUT)}}))
    out, log = tmp_path / "out", tmp_path / "log"
    proc = _dynrl("run", "-c", cfg, "-o", out, log=log)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out / "config.yaml").is_file() and proc.poll() is None:
            time.sleep(0.1)  # the config is written: the runs start
        time.sleep(3.0)
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = log.read_text()
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), text
    word = "interrupted" if sig == signal.SIGINT else "terminated"
    assert f"{word}; 0 of 2 runs are saved in {out}, run the same command to resume" in text, text
    assert "Traceback" not in text and "Aborted" not in text


def test_ctrl_c_during_a_plot_prints_no_traceback(tmp_path: Path) -> None:
    """Ctrl-C to the plot's process group while it draws: it exits with 130 (or 0 when it
    had just finished), prints no traceback and leaves no process behind."""
    from dynrl_cli.analysis.synthetic import write_synthetic

    d = tmp_path / "r"
    write_synthetic(d, seeds=13, starts=(20,), episodes=60, duration=10, nochange=True)
    log, figs = tmp_path / "log", tmp_path / "f"
    proc = _dynrl("plot", d, "--out", figs, "--dpi", "20", log=log)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not any(figs.glob("*.png")):
        time.sleep(0.05)  # it is drawing
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=60)
    text = log.read_text()
    assert proc.returncode in (0, 130), text
    assert "Traceback" not in text, text
    assert _gone(proc.pid), _session(proc.pid)

"""The third red-team round (issue 28), one test per class of defect, each reproducing
the examples the round tried: code from a cache folder, silently wrong numbers, data
loss, hangs and leaks, and tracebacks or wrong messages."""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT, cli_fails, write_sweep
from typer.testing import CliRunner

from dynrl_cli import api
from dynrl_cli.cli import app
from dynrl_cli.config import ConfigError
from dynrl_cli.experiment import parallel, store
from dynrl_cli.world.layout import Layout, LayoutError, load_layout

REPO = Path(__file__).resolve().parents[1]
TINY = {"name": "t3", "episodes": 4, "seeds": [0, 1], "max_steps": 1500, "agent": {"method": "PD"},
        "change": {"start_episode": 1, "duration_episodes": 1}, "world": {"layout": str(PAPER_LAYOUT)}}


def _invoke(*args: object) -> object:
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert "Traceback" not in res.output, res.output
    return res


def _cfg(tmp: Path, fname: str = "c.yaml", **over: object) -> Path:
    p = tmp / fname
    p.write_text(yaml.safe_dump({**TINY, **over}))
    return p


# ---------------------------------------------------------------------------------------
# class 1: code from a cache folder (numba's; the facts cache is removed by issue 31)


def _configure_in_child(xdg: Path) -> tuple[str, str]:
    """configure() in a fresh process with XDG_CACHE_HOME=xdg: (its folder, its stderr)."""
    env = {**os.environ, "XDG_CACHE_HOME": str(xdg), "PYTHONPATH": str(REPO)}
    env.pop("NUMBA_CACHE_DIR", None)
    res = subprocess.run([sys.executable, "-c", "import os, dynrl_cli; print(os.environ['NUMBA_CACHE_DIR'])"],
                         env=env, capture_output=True, text=True, timeout=60, check=True)
    return res.stdout.strip(), res.stderr


def test_numbas_cache_is_used_only_when_private(tmp_path: Path) -> None:
    from dynrl_cli import _jitcache

    own = tmp_path / "ok"
    folder, err = _configure_in_child(own)
    assert folder == str(own / "dynrl" / "numba" / _jitcache.fingerprint()) and err == ""
    for d in (own / "dynrl", own / "dynrl" / "numba", Path(folder)):
        assert stat.S_IMODE(d.stat().st_mode) == 0o700  # created private
    # an earlier version's folder, readable by all but writable by nobody else, with a file
    # numba wrote under umask 002: used, and closed to group and others
    old = tmp_path / "old"
    fp = old / "dynrl" / "numba" / _jitcache.fingerprint()
    fp.mkdir(parents=True)
    for d in (old / "dynrl", old / "dynrl" / "numba", fp):
        d.chmod(0o755)
    (fp / "kernel.nbi").write_bytes(b"index")
    (fp / "kernel.nbi").chmod(0o664)
    got, err = _configure_in_child(old)
    assert got == str(fp) and err == "" and stat.S_IMODE(fp.stat().st_mode) == 0o700
    # planted: a folder others can write, a FIFO among the entries, a symlinked index
    for case in ("writable", "fifo", "symlink"):
        xdg = tmp_path / case
        fp = xdg / "dynrl" / "numba" / _jitcache.fingerprint()
        fp.mkdir(parents=True)
        if case == "writable":
            fp.chmod(0o777)
        elif case == "fifo":
            os.mkfifo(fp / "kernel.nbi")
        else:
            (tmp_path / "evil.nbi").write_bytes(b"planted")
            (fp / "kernel.nbi").symlink_to(tmp_path / "evil.nbi")
        got, err = _configure_in_child(xdg)
        assert got != str(fp) and "dynrl-numba-" in got, case  # a fresh private folder
        assert "warning: numba's cache folder is not private" in err, (case, err)
        assert not Path(got).exists()  # removed when the process ended


# ---------------------------------------------------------------------------------------
# class 2: silently wrong numbers


@pytest.mark.slow
def test_an_interrupted_dask_sweep_writes_nothing_after_it_ends(tmp_path: Path) -> None:
    """SIGTERM arrives as a KeyboardInterrupt in the client; tasks still running on the
    workers must not write into --out once run_dask has returned (the lock is free)."""
    distributed = pytest.importorskip("distributed")
    sw = api.load_sweep(write_sweep(tmp_path / "sw", grid={"agent.method": ["PD"]}, seeds=list(range(8)),
                                    set={"episodes": 40, "change.start_episode": 10}))
    out = tmp_path / "out"
    runs = sw.runs()
    with store.open_results(out, sw.saved(), False, {r.key: r.spec.episodes for r in runs}), \
            distributed.LocalCluster(processes=False, n_workers=2, threads_per_worker=1,
                                     dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        at_interrupt: list[set[str]] = []

        def executing() -> int:  # tasks whose threads still run (cancelled or not)
            return sum(len(w.state.executing) for w in cluster.workers.values())

        running: list[int] = []

        def interrupt(steps: int, episodes: int, runs: int) -> None:
            # the first report (8 tasks on 2 workers: the others run, or wait to)
            at_interrupt.append({p.name for p in out.rglob("*") if p.is_file()})
            running.append(executing())
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            parallel.run_dask(out, runs, interrupt, client, workers=8)
        after = {p.name for p in out.rglob("*") if p.is_file()}
        deadline = time.monotonic() + 60
        while executing() and time.monotonic() < deadline:
            time.sleep(0.1)  # the cancelled tasks run on to their end, and try to write
        final = {p.name for p in out.rglob("*") if p.is_file()}
    assert running and running[0] > 0, "no task was running: the test shows nothing"
    assert final == after, sorted(final - after)  # nothing written after the client's end
    assert not list(out.glob(f"{store.STAGING_PREFIX}*"))
    # a new sweep into that folder fences off a killed client's staging folder too
    staging = store.new_staging(out)
    with store.staged(staging):
        store.write_text("x", out / "a.txt")
    store.fence_all(out)
    with store.staged(staging), pytest.raises(FileNotFoundError):
        store.write_text("late", out / "b.txt")
    assert not (out / "b.txt").exists() and (out / "a.txt").read_text() == "x"


def test_findings_refuses_a_folder_twice_or_a_copy(ref: tuple, tmp_path: Path) -> None:
    _, out, _ = ref
    cli_fails(["findings", str(out), str(out)], f"results folder {out} is given twice")
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    cli_fails(["findings", str(out), str(copy)], "is in more than one of", "is one folder a copy")
    assert "refuses" in (REPO / "docs" / "errors.md").read_text()


@pytest.mark.parametrize("param", ["metric.tol=nan", "metric.tol=inf", "metric.tol=-inf",
                                   "classify.rise_k=nan", "classify.rise_floor=inf",
                                   "metric.seed=-1", "metric.n_boot=1000000000"])
def test_plot_params_are_finite_and_in_range(param: str, tmp_path: Path) -> None:
    # checked before the folder is read: nothing else is needed
    out = cli_fails(["plot", str(tmp_path / "none"), "--param", param], f"--param {param.split('=')[0]}")
    assert "finite" in out or "seed must be" in out or "<= 1,000,000" in out, out


def test_the_changing_walls_whole_sweep_is_checked_against_the_start() -> None:
    from dynrl_cli.world.geometry import point_segment_distance
    from dynrl_cli.world.validate import validate_layout

    # a wall pivoting at the top whose free end sweeps the floor: at y = 26 it passes the
    # start between the 11 positions the old check sampled (each more than 25 mm away)
    x = 250 + 75 * (454 / 475)
    data = {"start": [x, 26.0], "goal": {"x_min": 400, "y_min": 400, "x_max": 500, "y_max": 500},
            "changing_wall": {"fixed_end": [250.0, 480.0], "free_end": [-500.0, 5.0],
                              "final_free_end": [1000.0, 5.0]}}
    lay = Layout.model_validate(data)
    sampled = [point_segment_distance.py_func(x, 26.0, *lay.changing_segment(p)) for p in np.linspace(0, 1, 11)]
    assert min(sampled) > 25.0  # the samples miss it
    inside = r"lies inside a wall \(needs 25.0 mm clearance, has 0.0 mm at change progress 0.6\)"
    with pytest.raises(LayoutError, match=inside):
        validate_layout(lay, 25.0)
    # a wall that only grows along its line, away from the start, is still fine
    ok = Layout.model_validate({**data, "start": [450.0, 50.0], "changing_wall": {
        "fixed_end": [0.0, 250.0], "free_end": [100.0, 250.0], "final_free_end": [200.0, 250.0]}})
    validate_layout(ok, 25.0)


@pytest.mark.parametrize(("patch", "needle"), [
    ({"grid": {"nx": True, "ny": 1}}, "grid.nx: Input should be a valid integer (got True)"),
    ({"room": {"width": "450", "height": 60.0}}, "room.width: Input should be a valid number (got '450')"),
    ({"start": ["30", 30.0]}, "start.0: Input should be a valid number"),
    ({"name": 5}, "name: Input should be a valid string"),
])
def test_layouts_are_strict_like_run_configs(patch: dict, needle: str, tmp_path: Path) -> None:
    p = tmp_path / "l.yaml"
    p.write_text(yaml.safe_dump({**CORRIDOR, **patch}))
    with pytest.raises(LayoutError, match="layout file .*" + needle.replace("(", r"\(").replace(")", r"\)")):
        load_layout(p)
    cli_fails(["layout", str(p)], needle)
    assert load_layout(PAPER_LAYOUT).grid.nx == 20  # plain numbers (ints as floats) still pass


# ---------------------------------------------------------------------------------------
# class 3: data loss


def test_results_folders_know_what_they_hold(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    # a foreign folder (a TensorBoard log) is refused, with or without --force, untouched
    tb = tmp_path / "tb"
    (tb / "runs").mkdir(parents=True)
    (tb / "runs" / "events.out.tfevents").write_text("mine")
    for extra in ([], ["--force"]):
        res = _invoke("run", "-c", cfg, "-o", tb, "-q", *extra)
        assert res.exit_code == 1 and "is not a dynrl results folder" in res.output, res.output
    assert sorted(p.name for p in tb.rglob("*")) == ["events.out.tfevents", "runs"]
    # a folder dynrl made carries the marker; --force deletes only the files dynrl wrote
    out = tmp_path / "out"
    assert _invoke("run", "-c", cfg, "-o", out, "-q").exit_code == 0
    assert json.loads((out / store.MARKER).read_text())["written_by"] == "dynrl"
    (out / "runs" / "notes.txt").write_text("keep")
    (out / "snapshots" / "mine").mkdir()
    res = _invoke("run", "-c", _cfg(tmp_path, "d.yaml", episodes=3), "-o", out, "-q", "--force")
    assert res.exit_code == 0, res.output
    assert (out / "runs" / "notes.txt").read_text() == "keep" and (out / "snapshots" / "mine").is_dir()
    assert len(store.run_files(out)) == 2
    # identity: reordered seeds or a new name are the same experiment (nothing recomputed)
    same = _cfg(tmp_path, "e.yaml", episodes=3, seeds=[1, 0], name="renamed")
    res = _invoke("run", "-c", same, "-o", out, "-q")
    assert res.exit_code == 0 and "2 of 2 runs already in" in res.output, res.output
    # another seed: the message says what differs and that --force would recompute identical runs
    res = _invoke("run", "-c", _cfg(tmp_path, "f.yaml", episodes=3, seeds=[0, 2]), "-o", out, "-q")
    assert res.exit_code == 1
    assert "(config.seeds: [0, 1] there, [0, 2] asked)" in res.output, res.output
    assert "--force would also recompute the 1 runs of the seeds both share" in res.output


def test_paths_and_names_are_checked_before_anything_is_written(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import tempfile

    cfg = _cfg(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    long = "x" * 300
    for out, needle in (("", "--out '': is empty"), ("~/x", "starts with '~', which is not expanded"),
                        (f"a/{long}", "has a name longer than 255 bytes")):
        for cmd in ("run", "sweep"):
            conf = cfg if cmd == "run" else write_sweep(tmp_path / "sw", grid={"agent.method": ["PD"]}, seeds=[0])
            cli_fails([cmd, "-c", str(conf), "-o", out, "-q"], needle)
    with pytest.raises(ConfigError, match="--out '': is empty"):
        api.run_to_dir(cfg, out="")
    cli_fails(["plot", str(tmp_path), "--out", ""], "--out '': is empty")
    cli_fails(["layout", str(PAPER_LAYOUT), "--out", "~/room.png"], "starts with '~'")
    # a sweep file named ...yaml without name: its stem '..' would name results/..
    dots = tmp_path / "sw" / "...yaml"
    shutil.copy(write_sweep(tmp_path / "sw", grid={"agent.method": ["PD"]}, seeds=[0]), dots)
    cli_fails(["sweep", "-c", str(dots), "-q"], "named by its file's stem '..'", "give the sweep a name: key")
    # a mapping sweep named ../x: refused, and no x.yaml written next to the temporary folder
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    with pytest.raises(ConfigError, match="name: must be 1 to 100 letters"):
        api.sweep({"name": "../x", "base": str(tmp_path / "sw" / "base.yaml"), "grid": {"agent.method": ["PD"]}},
                  out=tmp_path / "never")
    assert not list(tmp_path.rglob("x.yaml"))
    # variants: "" and 300 characters are refused before anything runs
    for name, needle in (("", "must not be empty"), (long, "at most 100 characters")):
        sw = write_sweep(tmp_path / "v", grid={"change.start_episode": [1]}, seeds=[0],
                         variants={name: {"agent.method": "QL"}})
        cli_fails(["sweep", "-c", str(sw), "-q", "-o", str(tmp_path / "vo")], needle)
    assert sorted(p.name for p in work.iterdir()) == [] and not (tmp_path / "vo").exists()


def test_figure_names_are_unique_and_written_atomically(tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    from dynrl_cli.analysis.figures import _slug, _suffix, save_figure

    assert _slug("pd-fast_2.b") == "pd-fast_2.b"  # plain names unchanged
    assert len({_slug("α"), _slug("β"), _slug("")}) == 3
    assert _slug("a b") != _slug("ab")
    assert _suffix((("variant", "a b"),), ["variant"]) != _suffix((("variant", "ab"),), ["variant"])

    class Killed(Figure):
        def savefig(self, fname: object, *a: object, **k: object) -> None:  # type: ignore[override]
            Path(str(fname)).write_bytes(b"\x89PNG half")  # a plot killed while writing
            raise KeyboardInterrupt

    path = tmp_path / "fig1_layout.png"
    with pytest.raises(KeyboardInterrupt):
        save_figure(Killed(), path)
    assert list(tmp_path.iterdir()) == []  # no truncated PNG under its name, no temporary file
    save_figure(Figure(figsize=(1, 1)), path, dpi=20)
    assert path.read_bytes()[:4] == b"\x89PNG"


# ---------------------------------------------------------------------------------------
# class 4: hangs and leaks


def test_a_scheduler_that_accepts_and_never_answers_times_out() -> None:
    pytest.importorskip("distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held: list[socket.socket] = []
    threading.Thread(target=lambda: held.extend([srv.accept()[0] for _ in range(4)]), daemon=True).start()
    t0 = time.monotonic()
    try:
        with pytest.raises(parallel.SweepError, match=r"\(waited 0.5 s\): no answer"):
            parallel.connect(f"tcp://127.0.0.1:{srv.getsockname()[1]}", timeout_s=0.5)
        assert time.monotonic() - t0 < 5.0
    finally:
        for s in [*held, srv]:
            s.close()


def test_snapshots_are_bounded_before_anything_allocates(tmp_path: Path) -> None:
    many = {**TINY, "episodes": 20_000, "seeds": list(range(8)),
            "record": {"snapshot_episodes": list(range(20_000))}}
    with pytest.raises(ConfigError, match="record.snapshot_episodes: List should have at most 10000 items"):
        api.run_to_dir(many, out=tmp_path / "o")
    big = {**many, "record": {"snapshot_episodes": list(range(5_000))}}
    with pytest.raises(ConfigError, match=r"5,000 snapshots of 400 states for 8 runs at once need 1.1 GB"):
        api.run_to_dir(big, out=tmp_path / "o")
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------
# class 5: tracebacks and wrong messages


def test_a_damaged_snapshot_is_recomputed_and_one_error_line_in_plot(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    out = tmp_path / "out"
    assert _invoke("run", "-c", cfg, "-o", out, "-q").exit_code == 0
    npz = sorted((out / "snapshots").glob("*.npz"))[0]
    npz.write_bytes(npz.read_bytes()[:40])  # truncated
    cli_fails(["plot", str(out), "--dpi", "20", "-o", str(tmp_path / "figs")], f"{npz} is damaged",
              "run the same command again to recompute its run")
    res = _invoke("run", "-c", cfg, "-o", out, "-q")
    assert res.exit_code == 0 and f"note: {store.run_path(out, npz.stem)} was damaged (its snapshot file" in res.output
    assert store.snapshot_problem(out, npz.stem) is None  # recomputed whole


def test_every_example_is_one_error_line(ref: tuple, tmp_path: Path) -> None:
    import numpy as np

    from dynrl_cli.yamlio import parse_yaml

    cfg = _cfg(tmp_path)
    _, done, _ = ref
    # findings --out: a folder, under a file, a literal ~
    cli_fails(["findings", str(done), "--out", str(tmp_path)], "is a folder; give a file name such as matrix.csv")
    cli_fails(["findings", str(done), "--out", str(cfg / "m.csv")], "is a file, not a folder")
    cli_fails(["findings", str(done), "--out", "~/m.csv"], "starts with '~'")
    # exponent floats, on the command line and through the API
    res = _invoke("config", "show", cfg, "--set", "agent.kappa=1e-3", "--set", "agent.tau=1.0e300")
    shown = yaml.safe_load(res.output)
    assert res.exit_code == 0 and shown["agent"]["kappa"] == 1e-3 and shown["agent"]["tau"] == 1e300
    got, _ = api.load_config(cfg, {"detector.theta_m": 1e-5, "episodes": np.int64(5),
                                   "world.layout": PAPER_LAYOUT, "agent.tau": np.float32(0.5)})
    assert got.detector.theta_m == 1e-5 and got.episodes == 5 and got.world.layout == str(PAPER_LAYOUT)
    with pytest.raises(ConfigError, match=r"overrides\['seeds'\]: a set has no order; give a list"):
        api.load_config(cfg, {"seeds": {0, 1}})
    with pytest.raises(ConfigError, match="agent.tau: Input should be a finite number"):
        api.load_config(cfg, {"agent.tau": math.nan})
    # a large plain YAML is not taken for aliases
    assert len(parse_yaml("seeds: [" + ", ".join(map(str, range(150_000))) + "]", "big")["seeds"]) == 150_000
    # an unknown section of --set is blamed on the --set
    cli_fails(["config", "show", str(cfg), "--set", "agnet.tau=0.2"],
              "--set agnet.tau: agnet: unknown key (did you mean agent?)")
    # a FIFO or /dev/zero as the config
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    cli_fails(["config", "show", str(fifo)], f"{fifo} is not a regular file (a FIFO)")
    cli_fails(["run", "-c", "/dev/zero", "-o", str(tmp_path / "z")], "/dev/zero is not a regular file (a device)")
    # a full disk during plot does not speak of resuming runs
    import errno

    full = OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "fig.png"))
    assert "resume" not in store.os_error(full, runs=False) and "resume" in store.os_error(full)


def test_vector_env_seeds_and_render(tmp_path: Path) -> None:
    from dynrl_cli.vector_env import DynamicPathPlanningVectorEnv

    env = DynamicPathPlanningVectorEnv(num_envs=2, change_kind="goal", change_start_episode=1,
                                       render_mode="rgb_array")
    for bad in (1.5, "abc", -1, [0, "1"], True):
        with pytest.raises(ValueError, match=r"reset: seed must be an int >= 0, a list of num_envs=2"):
            env.reset(seed=bad)  # type: ignore[arg-type]
    env.reset(seed=3)
    assert env.np_random_seed == (3, 4)
    before = env.render()[0]  # type: ignore[index]
    env.reset(options={"episode": 5})  # after the goal change
    after = env.render()[0]  # type: ignore[index]
    top_left, top_right = (10, 10), (10, 245)  # goal_after and the first goal, in pixels
    assert (after[top_left] == before[top_right]).all() and not (after[top_left] == before[top_left]).all()
    assert not (after[top_right] == before[top_right]).all()


def test_progress_after_an_interruption_or_a_retry() -> None:
    from dynrl_cli.progress import EpisodeProgress

    stream = io.StringIO()
    with pytest.raises(KeyboardInterrupt), EpisodeProgress(100, 2, label="sw", stream=stream, every_s=60):
        raise KeyboardInterrupt
    assert stream.getvalue().splitlines()[-1].startswith("sw: stopped, 0/100 episodes")
    # a Dask task retried after its worker died is counted once
    seen = [0, 0, 0]

    def on(steps: int, eps: int, runs: int) -> None:
        seen[0] += steps
        seen[1] += eps
        seen[2] += runs

    count = parallel._AttemptCounter(on)
    count(500, 60, 0, 0, "first")
    count(100, 40, 1, 1, "other")
    count(900, 100, 1, 0, "retry")  # task 0 run again from the start, whole
    count(50, 10, 0, 0, "first")  # a late report of the attempt that died
    assert seen == [1000, 140, 2]


def test_bench_counts_the_reference_runs_it_ran() -> None:
    res = _invoke("bench", "--runs", "2", "--episodes", "2", "--reference-runs", "50")
    assert res.exit_code == 0, res.output
    assert "reference on 2 runs; --reference-runs 50 is more than the 2 runs" in res.output
    assert "of 2 runs identical" in res.output and "of 50" not in res.output

"""Start-up: light commands import nothing heavy; the engine compiles once, before runs."""

from __future__ import annotations

import subprocess
import sys

from typer.testing import CliRunner

from dynrl_cli.cli import app

HEAVY = ("gymnasium", "numba", "pandas", "pymunk", "pydantic", "matplotlib", "dask",
         "distributed", "pyarrow", "numpy")


def _proc(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def _python(code: str) -> str:
    proc = _proc(code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip()


def test_version_and_help_import_none_of_the_heavy_packages() -> None:
    for flag in ("--version", "--help"):
        out = _python(
            "import sys\n"
            "from dynrl_cli.cli import main\n"
            f"sys.argv = ['dynrl', '{flag}']\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            f"print('LOADED', sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
        assert out.splitlines()[-1] == "LOADED []", (flag, out[-300:])


def test_env_registers_when_gymnasium_is_imported_after_dynrl() -> None:
    out = _python(
        "import sys\n"
        "import dynrl_cli\n"
        "print('gymnasium' in sys.modules)\n"
        "import gymnasium\n"
        "print('dynrl/DynamicPathPlanning-v0' in gymnasium.registry)\n"
        "env = gymnasium.make('dynrl/DynamicPathPlanning-v0')\n"
        "print(env.unwrapped.__class__.__name__)\n")
    assert out.splitlines() == ["False", "True", "DynamicPathPlanningEnv"]


def test_compile_command_leaves_the_cache_warm() -> None:
    from dynrl_cli.experiment import warmup

    out = CliRunner().invoke(app, ["compile"])
    assert out.exit_code == 0, out.output
    assert ("compiled in" in out.stdout) or ("loaded in" in out.stdout)
    assert warmup.cached(warmup.LEAN) and warmup.cached(warmup.FULL)
    said: list[str] = []
    assert warmup.ensure_compiled(said.append, full=warmup.BOTH) == 0.0  # nothing to compile
    assert said == []


def test_whole_process_bench_times_a_real_run() -> None:
    from dynrl_cli.bench_process import whole_process

    d = whole_process(seeds=2, episodes=3, start=1, duration=1)
    assert d["engine_steps"] > 0 and d["reference_steps"] > 0 and d["reference_runs"] == 2
    assert d["run_wall_s"] > 0 and d["run_cpu_s"] > 0
    assert d["ratio"] == d["reference_s_for_engine_steps"] / d["run_wall_s"]
    # the reference's cost is per step: scaled to the engine's steps
    assert abs(d["reference_s_for_engine_steps"]
               - d["reference_s"] / d["reference_steps"] * d["engine_steps"]) < 1e-9


def test_numba_starts_without_scipy_linalg_and_blas_still_works() -> None:
    """Numba's first use does not import scipy.linalg; np.dot of floats (which asks
    whether BLAS is there) still compiles and agrees with NumPy, importing it then."""
    out = _python(
        "import sys\n"
        "import dynrl_cli\n"
        "import numba, numpy as np\n"
        "f = numba.njit(lambda a: a.sum())\n"
        "f(np.ones(3))\n"
        "print('scipy.linalg' in sys.modules)\n"
        "g = numba.njit(lambda a, b: np.dot(a, b))\n"
        "a, b = np.arange(4.0), np.linspace(0, 1, 4)\n"
        "print(g(a, b) == np.dot(a, b), 'scipy.linalg' in sys.modules)\n")
    assert out.splitlines()[-2:] == ["False", "True True"]


def test_fast_exit_runs_atexit_flushes_and_keeps_the_status(tmp_path) -> None:
    mark = tmp_path / "atexit"
    proc = _proc("import atexit, sys\n"
                 "from dynrl_cli.cli import fast_exit\n"
                 f"atexit.register(lambda: open({str(mark)!r}, 'w').write('ran'))\n"
                 "sys.stdout.write('unflushed')\n"
                 "fast_exit(3)\n")
    assert proc.returncode == 3
    assert proc.stdout == "unflushed"
    assert mark.read_text() == "ran"


def test_fast_exit_waits_for_a_live_thread(tmp_path) -> None:
    """With a non-daemon thread still running, the exit is Python's own, which joins it."""
    mark = tmp_path / "thread"
    proc = _proc("import threading, time\n"
                 "from dynrl_cli.cli import fast_exit\n"
                 f"threading.Thread(target=lambda: (time.sleep(0.3), open({str(mark)!r}, 'w')"
                 ".write('done'))).start()\n"
                 "fast_exit('bye')\n")
    assert proc.returncode == 1
    assert "bye" in proc.stderr
    assert mark.read_text() == "done"


def test_the_command_exits_with_its_status() -> None:
    ok = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", "--version"],
                        capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.startswith("dynrl ")
    bad = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", "run", "--config",
                          "no-such-file.yaml"], capture_output=True, text=True)
    assert bad.returncode != 0 and "no-such-file.yaml" in bad.stderr

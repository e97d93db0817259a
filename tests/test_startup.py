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


def test_env_registers_in_every_documented_import_order() -> None:
    """Gymnasium first, then dynrl_cli; dynrl_cli.env in any order; and Gymnasium's
    ``module:id`` form after a bare ``import dynrl_cli`` (which leaves Gymnasium unloaded)."""
    make = ("env = gymnasium.make('{}')\n"
            "print(env.unwrapped.__class__.__name__)\n")
    assert _python("import gymnasium\nimport dynrl_cli\n"
                   + make.format("dynrl/DynamicPathPlanning-v0")).splitlines() == ["DynamicPathPlanningEnv"]
    assert _python("import dynrl_cli.env\nimport gymnasium\n"
                   + make.format("dynrl/DynamicPathPlanning-v0")).splitlines() == ["DynamicPathPlanningEnv"]
    out = _python("import sys\nimport dynrl_cli\nprint('gymnasium' in sys.modules)\nimport gymnasium\n"
                  "print('dynrl/DynamicPathPlanning-v0' in gymnasium.registry)\n"
                  + make.format("dynrl_cli.env:dynrl/DynamicPathPlanning-v0"))
    assert out.splitlines() == ["False", "False", "DynamicPathPlanningEnv"]


def test_no_import_hook_is_installed() -> None:
    """Importing the package and the CLI leaves sys.meta_path as Python made it."""
    out = _python("import sys\nbefore = list(sys.meta_path)\n"
                  "import dynrl_cli, dynrl_cli.cli\nprint(sys.meta_path == before)\n")
    assert out == "True"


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


def test_the_command_exits_with_its_status() -> None:
    ok = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", "--version"],
                        capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.startswith("dynrl ")
    bad = subprocess.run([sys.executable, "-m", "dynrl_cli.cli", "run", "--config",
                          "no-such-file.yaml"], capture_output=True, text=True)
    assert bad.returncode != 0 and "no-such-file.yaml" in bad.stderr

"""Out of the box: the README's and the quickstart's commands run as written (the long ones
with tiny settings appended), the configs are found by name, and the output of run,
sweep, plot and findings fits an 80-column terminal."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, write_sweep
from typer.testing import CliRunner

from dynrl_cli import packaged
from dynrl_cli.cli import app
from dynrl_cli.config import is_sweep

DOCS = [REPO / "README.md", REPO / "docs" / "quickstart.md"]
#: Appended to a documented run or sweep to make it take seconds (later --set win).
TINY = ["--set", "episodes=4", "--set", "seeds=[0]", "--set", "max_steps=300"]
TINY_CHANGE = ["--set", "change.start_episode=1", "--set", "change.duration_episodes=2"]
#: Documented commands not run here, and why.
NOT_RUN = {
    "bench": "a benchmark of minutes (tests/test_bench.py runs it small)",
    "--install-completion": "changes the user's shell startup files",
    "--show-completion": "needs the shell it is run from (tests/cli/test_app.py)",
}


def _documented() -> list[tuple[str, list[str]]]:
    """Every ``.venv/bin/dynrl ...`` line of the bash blocks of the README and the
    quickstart, in order, as (page, argv without the program)."""
    out = []
    for page in DOCS:
        for block in re.findall(r"^```bash\n(.*?)^```", page.read_text(), flags=re.S | re.M):
            for line in block.splitlines():
                argv = shlex.split(line, comments=True)
                if argv and argv[0] == ".venv/bin/dynrl":
                    out.append((page.name, argv[1:]))
    return out


def _exe() -> list[str]:
    exe = Path(sys.executable).parent / "dynrl"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "dynrl_cli.cli"]


def test_the_docs_list_the_commands_this_test_runs() -> None:
    cmds = [" ".join(a) for _, a in _documented()]
    for want in ("run quick", "run pd --set episodes=300 --set change.start_episode=100", "sweep paper",
                 "sweep no_change", "plot results/paper --control results/no_change",
                 "findings results/paper results/no_change", "config show pd --set episodes=300",
                 "layout paper --out results/room.png"):
        assert any(c.startswith(want) for c in cmds), (want, cmds)


def test_readme_and_quickstart_commands_run_as_written(tmp_path: Path) -> None:
    # from an empty folder (the results go to its results/), in the documents' order, so
    # that plot and findings read what the sweeps before them wrote
    ran = 0
    for page, argv in _documented():
        if argv == ["run", "quick"]:
            continue  # as written, below (slow)
        if any(a in NOT_RUN for a in argv[:2]):
            continue
        extra = []
        if argv[0] in ("run", "sweep", "animate"):
            extra = TINY + (TINY_CHANGE if argv[0] != "sweep" else []) + (
                ["--workers", "1"] if argv[0] == "sweep" else [])
        if argv[0] in ("run", "sweep"):
            extra.append("--quiet")
        full = [*_exe(), *argv, *extra]
        res = subprocess.run(full, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, f"{page}: {' '.join(argv)}\n{res.stdout}\n{res.stderr}"
        assert "Traceback" not in res.stderr
        ran += 1
    assert ran >= 8
    assert (tmp_path / "results" / "paper" / "figures" / "summary.csv").is_file()
    assert (tmp_path / "results" / "room.png").is_file() and (tmp_path / "results" / "pd.gif").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name != "results"]  # nothing outside results/


def _shown_block(page: Path, marker: str) -> list[str]:
    text = page.read_text().split(marker, 1)[1]
    block = re.search(r"```text\n(.*?)```", text, flags=re.S)
    assert block is not None
    return [ln.rstrip() for ln in block.group(1).splitlines() if ln.strip()]


@pytest.mark.slow
def test_readme_first_run_as_written_detects_and_prints_what_the_readme_shows(tmp_path: Path) -> None:
    res = subprocess.run([*_exe(), "run", "quick"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=1200, env={**__import__("os").environ, "COLUMNS": "100"})
    assert res.returncode == 0, res.stderr
    lines = [ln.rstrip() for ln in res.stdout.splitlines() if ln.strip()]
    pd_row = next(ln for ln in lines if ln.lstrip().startswith("method=PD"))
    assert float(pd_row.split()[-2]) > 0, res.stdout  # det/run: PD detects
    assert any(ln.startswith("PD - QL: ") for ln in lines), res.stdout
    assert "PD made no detection" not in res.stdout
    shown = _shown_block(REPO / "README.md", "<!-- dynrl:readme-quick")
    for ln in shown:  # the README's numbers are this command's (regenerate them with it)
        assert ln in lines, f"README shows {ln!r}; dynrl run quick printed:\n{res.stdout}"


def test_configs_found_by_name_and_packaged() -> None:
    assert packaged.find("paper") == packaged.CONFIGS / "paper.yaml"
    assert packaged.find("no_change") == packaged.CONFIGS / "sweeps" / "no_change.yaml"
    assert packaged.find("paper", layout=True) == packaged.CONFIGS / "layouts" / "paper.yaml"
    assert packaged.find("configs/pd.yaml").resolve() == (packaged.CONFIGS / "pd.yaml").resolve()
    assert is_sweep(packaged.find("quick")) and not is_sweep(packaged.find("pd"))
    # the packaged folder is the repository's configs/ (one copy: a link)
    assert (REPO / "dynrl_cli" / "configs").resolve() == (REPO / "configs").resolve()
    res = CliRunner().invoke(app, ["run", "nothing-of-that-name"])
    assert res.exit_code == 1 and "nor one of the configs that ship with dynrl: " in res.output
    assert "quick" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(app, ["run", "pd", "--config", "ql"])
    assert res.exit_code == 1 and "two configs given" in res.output


def _lines_over(text: str, width: int) -> list[str]:
    return [ln for ln in text.splitlines() if len(ln) > width]


def test_run_sweep_plot_findings_fit_80_columns(tmp_path: Path, tiny_config: Path) -> None:
    r = CliRunner()
    env = {"COLUMNS": "80"}
    outputs = {}
    res = r.invoke(app, ["run", str(tiny_config), "--out", str(tmp_path / "run")], env=env)
    outputs["run"] = res
    sw = write_sweep(tmp_path / "sw")
    res = r.invoke(app, ["sweep", str(sw), "--out", str(tmp_path / "sweep"), "--workers", "1"], env=env)
    outputs["sweep"] = res
    outputs["plot"] = r.invoke(app, ["plot", str(tmp_path / "sweep"), "--out", str(tmp_path / "fig")], env=env)
    outputs["findings"] = r.invoke(app, ["findings", str(tmp_path / "sweep")], env=env)
    for name, res in outputs.items():
        assert res.exit_code == 0, (name, res.output)
        text = res.stdout + res.stderr
        assert len(text.splitlines()) > 3, (name, text)
        assert not _lines_over(text, 80), (name, _lines_over(text, 80))
    # the same tables are wider on a wider terminal: the width is followed, not fixed
    wide = r.invoke(app, ["plot", str(tmp_path / "sweep"), "--out", str(tmp_path / "fig")],
                    env={"COLUMNS": "200"})
    assert max(len(ln) for ln in wide.stdout.splitlines()) > 80


def test_plot_and_findings_json(tmp_path: Path, ref: tuple[Path, Path, object]) -> None:
    import json

    _, out, _ = ref
    res = CliRunner().invoke(app, ["plot", str(out), "--out", str(tmp_path / "f"), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert {"summary", "ranking", "paired", "classification", "files"} <= set(data)
    res = CliRunner().invoke(app, ["findings", str(out), "--json"])
    assert res.exit_code == 0, res.output
    assert "matrix" in json.loads(res.stdout)

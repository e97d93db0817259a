"""The documentation as a new user meets it: the quickstart's commands, the generated
references, and the examples in the how-tos, checked against the code.

The site itself is built by `make test` (`mkdocs build --strict`), not here.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
import types
import typing
from pathlib import Path
from types import ModuleType
from typing import Union

import pytest
import yaml
from conftest import REPO
from pydantic import BaseModel
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.config import RunConfig

DOCS = REPO / "docs"
runner = CliRunner()


def _load_hook() -> ModuleType:
    path = DOCS / "hooks" / "gen_reference.py"
    spec = importlib.util.spec_from_file_location("dynrl_docs_gen_reference", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


gen = _load_hook()


def _dynrl() -> str:
    exe = Path(sys.executable).parent / "dynrl"
    if not exe.is_file():
        pytest.skip("the dynrl console script is not installed next to this Python")
    return str(exe)


def _code_blocks(page: Path, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", page.read_text(), flags=re.S | re.M)


# ---------------------------------------------------------------------------------------
# the quickstart, walked as a new user would: the Makefile's `paper` commands, tiny


TINY = ["--set", "episodes=4", "--set", "seeds=[0]", "--set", "max_steps=300"]
TINY_RUN = ["--set", "change.start_episode=1", "--set", "change.duration_episodes=2"]


def _paper_commands(bin_dir: Path, out: Path) -> list[list[str]]:
    cmds = []
    for line in gen.make_recipe("paper"):
        line = (line.lstrip("@-+ ").replace("$(BIN)", str(bin_dir)).replace("$(OUT)", str(out))
                .replace("$(NO_CHANGE)", str(out.parent / "no_change"))
                .replace("$(CLOSED)", str(out.parent / "closed_room")))
        argv = shlex.split(line)
        if not argv or Path(argv[0]).name != "dynrl":
            continue
        left = re.findall(r"\$\([A-Z_]+\)", line)
        assert not left, f"the paper recipe uses {left}; teach this test what they are"
        cmds.append(argv)
    return cmds


def _option(argv: list[str], *names: str) -> str | None:
    for i, a in enumerate(argv[:-1]):
        if a in names:
            return argv[i + 1]
    return None


def _promised(argv: list[str], cwd: Path) -> list[Path]:
    """The files docs/quickstart.md promises for one command."""
    sub = argv[1]
    if sub in ("run", "sweep"):
        out = _option(argv, "--out", "-o")
        assert out, f"{' '.join(argv)}: the quickstart documents --out"
        d = cwd / out
        files = [d / "config.yaml", d / "runs"]
        return files + ([d / "snapshots"] if sub == "run" else [d / "manifest.jsonl"])
    if sub == "plot":
        figdir = _option(argv, "--out", "-o")
        results = next(a for a in argv[2:] if not a.startswith("-"))
        d = cwd / figdir if figdir else cwd / results / "figures"
        return [d / "summary.csv", d / "classification.csv", d / "fig1_layout.png"]
    return []


def test_quickstart_make_paper_commands_make_what_the_page_promises(tmp_path: Path) -> None:
    # from the top of the repository, as make runs them, with $(OUT) in a temporary folder
    exe = Path(_dynrl())
    out = tmp_path / "results" / "paper"
    cmds = _paper_commands(exe.parent, out)
    assert cmds, "the Makefile's paper target runs no dynrl command"
    for argv in cmds:
        extra = TINY + (TINY_RUN if argv[1] == "run" else []) + (["--workers", "1"] if argv[1] == "sweep" else [])
        full = argv + (extra + ["--quiet"] if argv[1] in ("run", "sweep") else [])
        res = subprocess.run(full, cwd=REPO, capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, f"{' '.join(full)}\n{res.stdout}\n{res.stderr}"
        assert "Traceback" not in res.stderr
        promised = _promised(argv, REPO)
        assert all(tmp_path in f.parents for f in promised), f"{' '.join(argv)} writes outside $(OUT)"
        for f in promised:
            assert f.exists(), f"{' '.join(argv)} did not make {f.relative_to(tmp_path)}"
    assert list(out.glob("**/runs/*.parquet"))
    page = (DOCS / "quickstart.md").read_text()
    assert "<!-- dynrl:make-paper -->" in page
    for sub in {a[1] for a in cmds}:
        assert f"`dynrl {sub}" in page, f"docs/quickstart.md does not say what dynrl {sub} writes"


def test_readme_keeps_the_two_commands_and_points_to_the_site() -> None:
    readme = (REPO / "README.md").read_text()
    assert "make paper" in readme and "make test" in readme
    assert "mkdocs serve" in readme
    assert (REPO / "Makefile").read_text().count("mkdocs build --strict") == 1


# ---------------------------------------------------------------------------------------
# the configuration reference is generated from the schema, and complete


def _walk(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every leaf field of ``model`` as a dotted path (an independent walk of the schema)."""
    out: list[str] = []
    for name, info in model.model_fields.items():
        tp = info.annotation
        args = typing.get_args(tp) if typing.get_origin(tp) in (Union, types.UnionType) else (tp,)
        subs = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        key = f"{prefix}{info.alias or name}"
        if subs:
            for s in subs:
                out += _walk(s, key + ".")
        else:
            out.append(key)
    return out


def _rows(markdown: str) -> dict[str, list[str]]:
    rows = {}
    for line in markdown.splitlines():
        m = re.match(r"^\| `([\w.\[\]]+)` \|(.*)\|$", line)
        if m:
            rows[m.group(1)] = [c.strip() for c in re.split(r"(?<!\\)\|", m.group(2))]
    return rows


def test_config_reference_lists_every_field_of_the_schema() -> None:
    md = gen.config_reference()
    rows = _rows(md)
    fields = _walk(RunConfig)
    assert len(fields) == len(set(fields)) and len(fields) > 20
    assert sorted(rows) == sorted(fields)
    assert gen.leaf_paths(gen.schema_sections(RunConfig)) == fields


def test_config_reference_shows_types_defaults_ranges_and_descriptions() -> None:
    rows = _rows(gen.config_reference())
    t, default, allowed, desc = rows["agent.alpha"]
    assert (t, default, allowed) == ("float", "`0.1`", "(0, 1]") and "Learning rate" in desc
    assert rows["agent.method"][2] == "one of `QL`, `PD`, `DynaQ`, `DynaQPlus`"
    assert rows["world.heading_noise_rad"][2] == "[0, 3.2]"
    assert rows["detector.theta_t"][2] == "≥ 1"
    assert rows["episodes"][2] == "[1, 10,000,000]"
    assert rows["seeds"][1] == "`[0, 1, ..., 19]`"
    # every field documents itself (house style: a description with its unit)
    missing = [k for k, r in rows.items() if not r[3]]
    assert not missing, f"config fields without a description: {missing}"


def test_config_reference_defaults_block_is_the_default_config() -> None:
    md = gen.config_reference()
    block = md.split("```yaml\n", 1)[1].split("```", 1)[0]
    assert RunConfig.model_validate(yaml.safe_load(block)) == RunConfig()


def test_layout_reference_lists_every_layout_field() -> None:
    from dynrl_cli.world.layout import Layout

    assert sorted(_rows(gen.layout_reference())) == sorted(_walk(Layout))


def test_marker_pages_exist() -> None:
    for marker in gen.GENERATORS:
        assert any(marker in p.read_text() for p in DOCS.rglob("*.md")), marker


# ---------------------------------------------------------------------------------------
# the CLI reference and every command's help


def test_cli_reference_covers_every_command_and_option() -> None:
    md = gen.cli_reference()
    paths = gen.command_paths()
    for p in ["dynrl", "dynrl run", "dynrl bench", "dynrl config show", "dynrl layout"]:
        assert p in paths
    for p in paths:
        assert f"## `{p}`" in md
    for opt in ["`--set KEY=VALUE`", "`--out PNG`", "`--radius MM`", "`--show-completion`"]:
        assert opt in md


@pytest.mark.parametrize("path", gen.command_paths())
def test_every_command_help_has_an_example(path: str) -> None:
    res = runner.invoke(app, [*path.split()[1:], "--help"], terminal_width=200)
    assert res.exit_code == 0, res.output
    assert "Example" in res.output, f"`{path} --help` shows no example"


# ---------------------------------------------------------------------------------------
# the how-tos' examples run


def test_own_room_example_is_valid_and_prints_what_the_page_shows(tmp_path: Path) -> None:
    page = DOCS / "howto" / "own-room.md"
    (room,) = [b for b in _code_blocks(page, "yaml") if "changing_wall" in b]
    p = tmp_path / "rooms" / "two_doors.yaml"
    p.parent.mkdir()
    p.write_text(room)
    res = runner.invoke(app, ["layout", str(p)])
    assert res.exit_code == 0, res.output
    shown = next(b for b in _code_blocks(page, "console") if "shortest path before" in b)
    for line in res.output.splitlines()[1:]:
        assert line in shown, f"{line!r} is not on docs/howto/own-room.md"

    bad = tmp_path / "rooms" / "bad.yaml"
    bad.write_text(room.replace("start: [200.0, 50.0]", "start: [300.0, 240.0]"))
    res = runner.invoke(app, ["layout", str(bad)])
    assert res.exit_code == 1
    err = next(b for b in _code_blocks(page, "console") if "error:" in b)
    msg = res.output.strip().split(": ", 2)[2]
    assert msg in err


def test_gymnasium_howto_q_learning_loop_runs() -> None:
    page = DOCS / "howto" / "gymnasium.md"
    (loop,) = [b for b in _code_blocks(page, "python") if "EPISODES" in b]
    res = subprocess.run([sys.executable, "-c", loop], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    steps = yaml.safe_load(res.stdout.split("steps per episode:", 1)[1])
    assert len(steps) == 40 and all(1 <= s <= 2000 for s in steps)


# ---------------------------------------------------------------------------------------
# the errors page lists the messages a user meets


ERRORS: list[tuple[list[str], str]] = [
    (["config", "show", "missing.yaml"], "config file not found"),
    (["config", "show", "{cfg}", "--set", "agent.colour=red"], "unknown key"),
    (["config", "show", "{cfg}", "--set", "agent.tau=0"], "Input should be greater than"),
    (["config", "show", "{cfg}", "--set", "agent.method=DQN"], "Input should be 'QL', 'PD', 'DynaQ' or 'DynaQPlus'"),
    (["config", "show", "{cfg}", "--set", "seeds=[1,1]"], "seeds must be distinct"),
    (["config", "show", "{cfg}", "--set", "detector.ema_short=30"], "must be smaller than ema_long"),
    (["config", "show", "{cfg}", "--set", "agent.tau"], "expected KEY=VALUE"),
    (["config", "show", "{cfg}", "--set", "agent.tau=[1"], "is not valid YAML"),
    (["config", "show", "{cfg}", "--set", "agent.method.x=1"], "is not a section"),
    (["layout", "missing.yaml"], "layout file not found"),
    (["layout", "{cfg}"], "Field required"),
    (["layout", "{layout}", "--radius", "0"], "must be in (0, 100] mm"),
]


@pytest.mark.parametrize(("args", "phrase"), ERRORS)
def test_errors_page_lists_the_message(args: list[str], phrase: str, tiny_config: Path) -> None:
    from conftest import PAPER_LAYOUT

    argv = [a.format(cfg=tiny_config, layout=PAPER_LAYOUT) for a in args]
    res = runner.invoke(app, argv)
    assert res.exit_code == 1 and phrase in res.output, res.output
    assert "Traceback" not in res.output
    assert phrase in (DOCS / "errors.md").read_text(), f"docs/errors.md lacks {phrase!r}"

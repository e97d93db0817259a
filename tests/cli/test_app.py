"""The app (dynrl_cli/cli/__init__.py): shell completion, help text reflowed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli_fails
from typer.testing import CliRunner

from dynrl_cli.cli import app

runner = CliRunner()


_fails = cli_fails


# ---------------------------------------------------------------------------------------
# shell completion (Typer's; see docs/quickstart.md)


def _dynrl() -> str:
    exe = Path(sys.executable).parent / "dynrl"
    if not exe.is_file():
        pytest.skip("the dynrl console script is not installed next to this Python")
    return str(exe)


def test_completion_script_and_completions() -> None:
    exe = _dynrl()
    env = {k: v for k, v in os.environ.items() if not k.startswith("_DYNRL")}
    script = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "source_bash"},
                            capture_output=True, text=True, timeout=60)
    assert script.returncode == 0 and "complete -o default -F _dynrl_completion dynrl" in script.stdout
    zsh = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "source_zsh"},
                         capture_output=True, text=True, timeout=60)
    assert "#compdef dynrl" in zsh.stdout
    words = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "complete_bash",
                                       "COMP_WORDS": "dynrl con", "COMP_CWORD": "1"},
                           capture_output=True, text=True, timeout=60)
    assert words.stdout.split() == ["config"]
    opts = subprocess.run([exe], env={**env, "_DYNRL_COMPLETE": "complete_bash",
                                      "COMP_WORDS": "dynrl layout x --ra", "COMP_CWORD": "3"},
                          capture_output=True, text=True, timeout=60)
    assert "--radius" in opts.stdout.split()


def test_completion_options_are_on() -> None:
    res = runner.invoke(app, ["--help"])
    assert "--install-completion" in res.output and "--show-completion" in res.output


def test_help_paragraphs_are_reflowed_and_examples_kept() -> None:
    from dynrl_cli.cli import _reflow

    doc = "First line\nof a paragraph.\n\nExample:\n\n    dynrl run --config a.yaml\n    dynrl plot x"
    assert _reflow(doc) == ("First line of a paragraph.\n\nExample:\n\n"
                            "    dynrl run --config a.yaml\n    dynrl plot x")
    # and the registered commands carry the reflowed text: no paragraph breaks mid-line
    from dynrl_cli.cli import app

    run = next(c for c in app.registered_commands if c.callback and c.callback.__name__ == "run")
    assert run.help is not None and "\nfile per seed" not in run.help
    assert "one Parquet file per seed" in run.help

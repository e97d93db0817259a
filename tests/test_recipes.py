"""The deep-RL how-to as it stands: its recipes learn the static room within 20k steps,
and its small examples run."""

from __future__ import annotations

import contextlib
import io
import re

import pytest
from conftest import REPO

DOCS = REPO / "docs"
PAGE = DOCS / "howto" / "deep-rl.md"
OPTIMUM = 15  # steps straight up from the start into the goal area (test_env checks it)


def _blocks(page: object, lang: str = "python") -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", page.read_text(), flags=re.S | re.M)  # type: ignore[attr-defined]


def _run(code: str) -> tuple[dict, str]:
    ns: dict = {"__name__": "__docs__"}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(PAGE), "exec"), ns)
    return ns, out.getvalue()


def _recipe(name: str) -> str:
    (code,) = [b for b in _blocks(PAGE) if b.startswith(f"# recipe: {name}\n")]
    steps = [int(x.replace("_", "")) for x in re.findall(r"total_timesteps=([\d_]+)", code)]
    assert steps and max(steps) <= 20_000  # the recipe learns in at most 20k steps
    return code


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dqn", "ppo"])
def test_the_recipe_learns_the_static_room_in_20k_steps(name: str) -> None:
    pytest.importorskip("stable_baselines3")
    ns, out = _run(_recipe(name))
    assert ns["greedy_steps"] <= 1.5 * OPTIMUM, out
    assert "goal reached in" in out


def test_the_small_examples_run() -> None:
    blocks = _blocks(PAGE)
    (macd,) = [b for b in blocks if "det = EntropyMacd()" in b]
    _, out = _run(macd)
    assert out.split() == ["change", "detected", "at", "sample", "604", "MACD", "-0.019"]
    (reg,) = [b for b in blocks if "register_detector(\"above\"" in b]
    from dynrl_cli.agents import registry

    try:
        ns, _ = _run(reg)
        assert registry.make_detector("above", level=0.1).update(0.2).drift_detected
    finally:
        registry._DETECTORS.pop("above", None)
        registry._REACTIONS.pop("log", None)
    (wrap,) = [b for b in blocks if "EntropyDetectionWrapper(gym.make" in b]
    ns, _ = _run(wrap)
    ns["env"].step(0)  # the wrapped env steps and feeds the detector
    assert ns["env"].watch.samples <= 1


def test_the_evaluation_env_example() -> None:
    (code,) = [b for b in _blocks(DOCS / "howto" / "gymnasium.md") if "set_episode(train" in b]
    _, out = _run(code)
    assert out.split() == ["130", "changing", "440.0"]

"""Hostile input: settings that validate but would give wrong results, YAML that hangs or
lies, and the small things (umask, --set merging, names as paths) a careful user meets."""

from __future__ import annotations

import math
import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.config import (
    AgentConfig,
    ConfigError,
    RunConfig,
    WorldConfig,
    apply_overrides,
    check_fields,
    config_warnings,
    load_run_config,
    validate_run_config,
)
from dynrl_cli.world.layout import Layout, LayoutError, layout_warnings, load_layout
from dynrl_cli.yamlio import MAX_SHOWN, YamlError, parse_yaml, show

runner = CliRunner()
REPO = Path(__file__).resolve().parents[1]

LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True))


def _err(data: dict, where: str = "f.yaml") -> str:
    with pytest.raises(ConfigError) as e:
        validate_run_config(data, where)
    return str(e.value)


# ---------------------------------------------------------------------------------------
# class 1: settings that validate but give wrong results


@pytest.mark.parametrize("world", [{"substeps": 20}, {"collision_slop_mm": 0.01},
                                   {"step_mm": 60.0, "substeps": 2}])
def test_the_solvers_old_settings_are_refused_with_a_message_that_says_so(world: dict) -> None:
    msg = _err({"world": world})
    key = "substeps" if "substeps" in world else "collision_slop_mm"
    assert f"world: {key} is no longer a setting: contact is exact" in msg
    assert f"delete world.{key}" in msg
    # a long step needs no sub-steps any more: the casts are exact whatever its length
    cfg = validate_run_config({"world": {"step_mm": 60.0}}, "f.yaml")
    assert cfg.world.step_mm == 60.0


@pytest.mark.parametrize(("key", "value"), [
    ("agent.q_init", math.nan), ("agent.q_init", math.inf), ("agent.tau", math.inf),
    ("agent.alpha", math.nan), ("agent.gamma", math.nan), ("world.heading_noise_rad", math.nan),
    ("world.step_mm", math.inf), ("world.agent_radius_mm", math.nan),
    ("detector.theta_m", math.inf), ("detector.page_hinkley.threshold", math.inf),
    ("detector.adwin.delta", math.nan),
])
def test_nan_and_inf_are_refused_with_the_field_named(key: str, value: float) -> None:
    data = apply_overrides({}, [f"{key}={value!s}".replace("nan", ".nan").replace("inf", ".inf")])
    msg = _err(data)
    assert f"f.yaml: {key}: Input should be a finite number" in msg, msg


def test_nan_anywhere_in_a_layout_is_refused(tmp_path: Path) -> None:
    cases = {
        "walls": {**CORRIDOR, "walls": [[[100.0, 0.0], [100.0, float("nan")]]]},
        "changing_wall.final_free_end": {**CORRIDOR, "changing_wall": {
            "fixed_end": [150.0, 0.0], "free_end": [150.0, 0.0], "final_free_end": [150.0, float("inf")]}},
        "start": {**CORRIDOR, "start": [float("inf"), 30.0]},
        "goal.x_max": {**CORRIDOR, "goal": {**CORRIDOR["goal"], "x_max": float("nan")}},
        "room.width": {**CORRIDOR, "room": {"width": float("inf"), "height": 60.0}},
    }
    for field, data in cases.items():
        p = tmp_path / "l.yaml"
        p.write_text(yaml.safe_dump(data))
        with pytest.raises(LayoutError) as e:
            load_layout(p)
        assert field in str(e.value) and "finite number" in str(e.value), str(e.value)
        res = runner.invoke(app, ["layout", str(p)])
        assert res.exit_code == 1 and "Traceback" not in res.output


def test_an_enormous_room_is_refused_quickly(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    p.write_text(yaml.safe_dump({**CORRIDOR, "room": {"width": 1e12, "height": 60.0}}))
    res = runner.invoke(app, ["layout", str(p)])
    assert res.exit_code == 1 and "room.width: Input should be less than or equal to 5000" in res.output


@pytest.mark.parametrize(("data", "needle"), [
    ({"seeds": [2**63]}, "seeds must be < 2**63"),
    ({"seeds": [2**64 + 5]}, "seeds must be < 2**63"),
    ({"episodes": "30"}, "episodes: Input should be a valid integer"),
    ({"episodes": 30.0}, "episodes: Input should be a valid integer"),
    ({"agent": {"tau": "0.1"}}, "agent.tau: Input should be a valid number"),
    ({"detector": {"reset_history": "yes"}}, "detector.reset_history: Input should be a valid boolean"),
    ({"max_steps": 10**12}, "max_steps: Input should be less than or equal to"),
    ({"change": {"start_episode": 10**30}}, "change.start_episode: Input should be less than or equal to"),
    ({"agent": {"q_init": 1e300}}, "agent.q_init: Input should be less than or equal to"),
    ({"name": "a/../../x"}, "name: must be 1 to 100 letters"),
    ({"name": ".."}, "name: must be 1 to 100 letters"),
    ({"name": "/tmp/x"}, "name: must be 1 to 100 letters"),
    ({"name": ""}, "name: must be 1 to 100 letters"),
])
def test_values_the_schema_refuses(data: dict, needle: str) -> None:
    assert needle in _err(data)


def test_an_int_is_a_valid_float_and_a_plain_name_passes() -> None:
    cfg = validate_run_config({"agent": {"alpha": 1}, "name": "pd-fast_2.b"}, "f.yaml")
    assert cfg.agent.alpha == 1.0 and isinstance(cfg.agent.alpha, float)


def test_the_env_can_reuse_the_schema_checks() -> None:
    """check_fields validates any argument set as a config section, naming the field."""
    assert check_fields(WorldConfig, "env", step_mm=10.0).step_mm == 10.0  # type: ignore[attr-defined]
    for bad, needle in [({"step_mm": -1.0}, "step_mm"), ({"heading_noise_rad": math.nan}, "finite"),
                        ({"substeps": 2.5}, "substeps is no longer a setting")]:
        with pytest.raises(ConfigError, match=needle):
            check_fields(WorldConfig, "env", **bad)
    with pytest.raises(ConfigError, match="env: q_init: Input should be a finite number"):
        check_fields(AgentConfig, "env", q_init=math.inf)


def test_warnings_for_legal_but_probably_wrong_settings(tmp_path: Path) -> None:
    assert config_warnings(RunConfig()) == []
    late = validate_run_config({"episodes": 100, "change": {"start_episode": 100}}, "f")
    assert "never changes" in config_warnings(late)[0]
    cut = validate_run_config({"episodes": 100, "change": {"start_episode": 50, "duration_episodes": 80}}, "f")
    assert "cut short" in config_warnings(cut)[0]
    assert config_warnings(validate_run_config(
        {"episodes": 100, "change": {"start_episode": 100, "kind": "none"}}, "f")) == []
    lay = Layout.model_validate({**CORRIDOR, "walls": [[[10.0, 10.0], [10.0, 10.0]],
                                                       [[100.0, 0.0], [100.0, -50.0]]]})
    w = layout_warnings(lay, "L")
    assert any("walls[0] has zero length" in x for x in w)
    assert any("walls[1]" in x and "reaches outside the room" in x for x in w)
    assert layout_warnings(load_layout(PAPER_LAYOUT)) == []
    # the CLI prints them and goes on
    p = tmp_path / "l.yaml"
    p.write_text(yaml.safe_dump({**CORRIDOR, "walls": [[[10.0, 10.0], [10.0, 10.0]]]}))
    res = runner.invoke(app, ["layout", str(p)])
    assert res.exit_code == 0 and "warning: " in res.output and "zero length" in res.output


def test_a_door_a_little_wider_than_the_disc_passes_as_the_docs_say() -> None:
    """The docs promise a door 2.5 mm wider than the diameter passes the layout check."""
    from dynrl_cli.world.geometry import shortest_path_length

    r = 25.0
    for x0 in (100.0, 101.1, 102.3, 103.7):
        door = 2 * r + 2.5
        lay = Layout.model_validate({
            "start": [450.0, 50.0], "goal": {"x_min": 425, "y_min": 425, "x_max": 500, "y_max": 500},
            "walls": [[[0.0, 250.0], [x0, 250.0]], [[x0 + door, 250.0], [500.0, 250.0]]],
            "changing_wall": {"fixed_end": [0, 0], "free_end": [0, 0], "final_free_end": [0, 0]}})
        assert np.isfinite(shortest_path_length(lay, 0.0, r)), x0
    assert "2.5 mm wider than the agent's diameter" in (REPO / "docs" / "errors.md").read_text()
    assert "at least 2.5 mm more than the diameter" in (REPO / "docs" / "howto" / "own-room.md").read_text()


# ---------------------------------------------------------------------------------------
# class 2: hangs; and YAML that lies (duplicate keys)


def test_billion_laughs_is_refused_at_once(tmp_path: Path) -> None:
    p = tmp_path / "laughs.yaml"
    p.write_text(LAUGHS)
    assert len(LAUGHS) < 1100
    for argv in (["config", "show", str(p)], ["run", "-c", str(p), "-o", str(tmp_path / "o")],
                 ["sweep", "-c", str(p), "-o", str(tmp_path / "o")], ["layout", str(p)]):
        t0 = time.perf_counter()
        res = runner.invoke(app, argv)
        assert time.perf_counter() - t0 < 5.0, argv
        assert res.exit_code == 1 and "aliases expand to more than 100,000 values" in res.output, res.output
        assert not (tmp_path / "o").exists()
    # and as a --set value
    ok = tmp_path / "ok.yaml"
    ok.write_text("name: ok\n")
    res = runner.invoke(app, ["config", "show", str(ok), "--set", "agent=" + LAUGHS])
    assert res.exit_code == 1 and "--set agent: value" in res.output and "aliases expand" in res.output


def test_a_large_rejected_value_is_shown_cut_short() -> None:
    big = {"agent": {"tau": list(range(100_000))}}
    t0 = time.perf_counter()
    msg = _err(big)
    assert time.perf_counter() - t0 < 2.0
    assert len(msg) < 250 and "..." in msg
    nested: list = []
    for _ in range(50):
        nested = [nested, nested]
    assert len(show(nested)) <= MAX_SHOWN
    assert len(show("x" * 10**6)) <= MAX_SHOWN


@pytest.mark.parametrize("text", ["a: 1\na: 2\n", "agent:\n  tau: 0.1\n  tau: 0.2\n"])
def test_duplicate_keys_are_refused(text: str, tmp_path: Path) -> None:
    with pytest.raises(YamlError, match="appears twice in one mapping"):
        parse_yaml(text, "f.yaml")
    p = tmp_path / "dup.yaml"
    p.write_text(text)
    res = runner.invoke(app, ["config", "show", str(p)])
    assert res.exit_code == 1 and "appears twice" in res.output


def test_one_yaml_wording_for_every_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1\n")
    runs = [runner.invoke(app, ["config", "show", str(bad)]), runner.invoke(app, ["layout", str(bad)])]
    for res in runs:
        assert res.exit_code == 1 and f"{bad} is not valid YAML at line" in res.output, res.output


def test_a_binary_layout_file_is_one_error_line(tmp_path: Path) -> None:
    p = tmp_path / "bin.yaml"
    p.write_bytes(bytes(range(256)) * 4)
    res = runner.invoke(app, ["layout", str(p)])
    assert res.exit_code == 1 and res.output.strip() == f"error: layout file {p} is not a text file"


# ---------------------------------------------------------------------------------------
# class 7: the rest


def test_set_section_merges_like_a_sweep_set(tmp_path: Path) -> None:
    ql = REPO / "configs" / "ql.yaml"
    cfg, _ = load_run_config(ql, ["agent={tau: 0.2}"])
    assert cfg.agent.method == "QL" and cfg.agent.tau == 0.2 and cfg.agent.q_init == 5.0
    res = runner.invoke(app, ["config", "show", str(ql), "--set", "agent={tau: 0.2}"])
    shown = yaml.safe_load(res.output)
    assert shown["agent"]["method"] == "QL" and shown["agent"]["tau"] == 0.2


def test_every_line_of_a_multi_problem_error_starts_with_error(tiny_config: Path, tmp_path: Path) -> None:
    for cmd in (["run", "-c", str(tiny_config), "-o", str(tmp_path / "o")],
                ["config", "show", str(tiny_config)]):
        res = runner.invoke(app, [*cmd, "--set", "agent.tau=0", "--set", "agent.alpha=2",
                                  "--set", "episodes=x"])
        lines = res.output.strip().splitlines()
        assert res.exit_code == 1 and len(lines) == 3, res.output
        assert all(line.startswith("error: ") for line in lines), res.output


def test_an_empty_config_is_refused_by_run_but_shown_by_config_show(tmp_path: Path) -> None:
    p = tmp_path / "empty.yaml"
    p.write_text("# nothing\n")
    res = runner.invoke(app, ["run", "-c", str(p), "-o", str(tmp_path / "o")])
    assert res.exit_code == 1 and "is empty; write at least one key" in res.output
    assert not (tmp_path / "o").exists()
    assert runner.invoke(app, ["config", "show", str(p)]).exit_code == 0


def test_a_name_cannot_escape_the_results_folder(tiny_config: Path, tmp_path: Path) -> None:
    os.chdir(tmp_path)
    res = runner.invoke(app, ["run", "-c", str(tiny_config), "--set", "name=a/../../x"])
    assert res.exit_code == 1 and "name: must be" in res.output
    assert not (tmp_path / "results").exists() and not (tmp_path.parent / "x").exists()


def test_files_honour_the_umask(tmp_path: Path) -> None:
    from dynrl_cli.experiment import store

    old = os.umask(0o022)
    store._umask.cache_clear()
    try:
        store.write_text("x", tmp_path / "a.txt")
        assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
        os.umask(0o077)
        store._umask.cache_clear()
        store.write_text("x", tmp_path / "b.txt")
        assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o600
    finally:
        os.umask(old)
        store._umask.cache_clear()


def test_a_malformed_scheduler_address_is_one_error_line(tmp_path: Path) -> None:
    from test_sweep import write_sweep

    # a one-run sweep: the address is checked after the sweep is loaded, whatever its size
    sw = write_sweep(tmp_path / "sw", grid={"agent.method": ["PD"]}, seeds=[0])
    for addr in ("tcp://host:notaport", "tcp://:::", "tcp://h:99999", "nothing"):
        res = runner.invoke(app, ["sweep", "-c", str(sw), "-o", str(tmp_path / "o"),
                                  "--scheduler", addr])
        assert res.exit_code == 1, res.output
        assert res.output.strip().splitlines()[-1].startswith(
            "error: --scheduler"), res.output
        assert "not a scheduler address" in res.output and "Traceback" not in res.output


def test_a_sweep_name_cannot_escape_the_results_folder(tmp_path: Path) -> None:
    from test_sweep import write_sweep

    sw = write_sweep(tmp_path)
    spec = yaml.safe_load(sw.read_text())
    sw.write_text(yaml.safe_dump({**spec, "name": "../../escaped"}))
    os.chdir(tmp_path)
    res = runner.invoke(app, ["sweep", "-c", str(sw), "-q", "-w", "1"])
    assert res.exit_code == 1 and "name: must be 1 to 100 letters" in res.output, res.output
    assert not (tmp_path.parent / "escaped").exists() and not (tmp_path / "results").exists()


def test_a_huge_grid_value_is_shown_cut_short(tmp_path: Path) -> None:
    from test_sweep import write_sweep

    sw = write_sweep(tmp_path, grid={"agent.tau": [list(range(50_000))]})
    res = runner.invoke(app, ["sweep", "-c", str(sw), "-q", "-w", "1", "-o", str(tmp_path / "o")])
    assert res.exit_code == 1 and len(res.output) < 400 and "..." in res.output, res.output

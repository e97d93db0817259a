"""The world's facts written with the results (``DIR/facts.json``): a run or sweep writes
them at its end, ``dynrl plot`` reads them in one process without numba or Pymunk, and
computes and writes them once for a folder written without them; the numbers and the
figures are the same either way."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dynrl_cli.analysis import worldfacts as W

PARAMS = ["-p", "metric.n_boot=30", "-p", "metric.band_boot=20", "--dpi", "30"]

#: Runs ``dynrl ARGS`` in this process, then prints which of these modules it loaded and
#: whether anything was unpickled (NumPy and pyarrow import ``pickle`` themselves, so its
#: presence in sys.modules says nothing; its loaders being called would).
DRIVER = """\
import pickle, sys
calls = []
for name in ("load", "loads"):
    real = getattr(pickle, name)
    setattr(pickle, name, lambda *a, real=real, name=name, **k: calls.append(name) or real(*a, **k))
from dynrl_cli.cli import main
sys.argv = ["dynrl", *sys.argv[1:]]
try:
    main()
except SystemExit as e:
    assert not e.code, e.code
print("LOADED", sorted(m for m in ("numba", "pymunk", "gymnasium") if m in sys.modules), "UNPICKLED", calls)
"""


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny sweep with a change (QL and PD, two seeds) and its no-change control, run by
    the engine: (changes, control)."""
    from typer.testing import CliRunner

    from dynrl_cli.cli import app

    root = tmp_path_factory.mktemp("facts")
    base = Path(__file__).resolve().parents[1] / "configs" / "pd.yaml"
    out = []
    for name, extra in (("changes", {"change.start_episode": 10, "change.duration_episodes": 5}),
                        ("control", {"change.kind": "none"})):
        cfg = root / f"{name}.yaml"
        cfg.write_text(yaml.safe_dump({"name": name, "base": str(base), "grid": {"agent.method": ["QL", "PD"]},
                                       "seeds": [0, 1], "set": {"episodes": 30, "max_steps": 3000, **extra}}))
        d = root / name
        res = CliRunner().invoke(app, ["sweep", "-c", str(cfg), "-o", str(d), "-w", "1"])
        assert res.exit_code == 0, res.output
        out.append(d)
    return out[0], out[1]


def _plot(*args: str | Path) -> str:
    # wide lines, so that a note naming a long path is not wrapped between words
    got = subprocess.run([sys.executable, "-c", DRIVER, "plot", *map(str, args), *PARAMS], capture_output=True,
                         text=True, timeout=600, env={**os.environ, "COLUMNS": "400"})
    assert got.returncode == 0, got.stderr[-3000:]
    return got.stdout + got.stderr


def _outputs(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


@pytest.mark.slow
def test_a_sweep_writes_its_facts_and_plot_reads_them_without_the_engine(folders: tuple[Path, Path],
                                                                         tmp_path: Path) -> None:
    changes, control = folders
    for d in folders:
        data = json.loads((d / W.FILE).read_text())
        assert data["format"] == W.FORMAT and data["version"] == W.VERSION
        asked = {e["question"] for e in data["facts"]}
        # no change: no affected states to ask for
        assert asked == set(W.QUESTIONS) - ({"affected"} if d == control else set()), asked
        assert all(e["key"]["layout"] in data["layouts"] for e in data["facts"] if "layout" in e["key"])
    refs = [e for e in json.loads((changes / W.FILE).read_text())["facts"] if e["question"] == "reference"]
    assert {e["key"]["kind"] for e in refs} == {"extend"}
    assert all(e["answer"]["closure_episode"] >= 10 for e in refs)  # not before the change starts
    before = {p: p.stat().st_mtime_ns for p in folders}

    text = _plot(changes, "--control", control, "--out", tmp_path / "read")
    assert "LOADED [] UNPICKLED []" in text, text
    assert "facts were computed" not in text
    assert {p: p.stat().st_mtime_ns for p in folders} == before  # nothing rewritten

    # the same folders without their facts: computed in the plot (the engine is loaded),
    # written with a note, and every table and figure the same bytes
    for d in folders:
        (d / W.FILE).rename(d / "facts.kept")
    try:
        text = _plot(changes, "--control", control, "--out", tmp_path / "computed")
        assert "LOADED ['gymnasium', 'numba', 'pymunk']" in text, text
        assert f"written to {changes / W.FILE}" in text
        assert json.loads((changes / W.FILE).read_text())["notes"] == [
            "computed by dynrl plot for results written without them"]
        assert not (control / W.FILE).exists()
        assert "LOADED [] UNPICKLED []" in _plot(changes, "--control", control, "--out", tmp_path / "again")
    finally:
        for d in folders:
            (d / "facts.kept").replace(d / W.FILE)
    read, computed = _outputs(tmp_path / "read"), _outputs(tmp_path / "computed")
    assert len(read) >= 10 and "fig1_layout.png" in read and "summary.csv" in read
    assert read.keys() == computed.keys()
    assert [n for n in read if read[n] != computed[n]] == []
    assert _outputs(tmp_path / "again") == read


def test_a_run_writes_its_facts_once(tmp_path: Path) -> None:
    """``dynrl run`` ends by writing the facts; running the same command again (every run
    already there) leaves the file as it is."""
    from typer.testing import CliRunner

    from dynrl_cli.cli import app

    cfg = Path(__file__).resolve().parents[1] / "configs" / "pd.yaml"
    args = ["run", "-c", str(cfg), "--set", "episodes=20", "--set", "seeds=[0]", "--set", "max_steps=2000",
            "-o", str(tmp_path / "r")]
    assert CliRunner().invoke(app, args).exit_code == 0
    f = tmp_path / "r" / W.FILE
    first = f.read_bytes()
    assert {e["question"] for e in json.loads(first)["facts"]} == set(W.QUESTIONS)
    mtime = f.stat().st_mtime_ns
    assert CliRunner().invoke(app, args).exit_code == 0
    assert f.stat().st_mtime_ns == mtime and f.read_bytes() == first


def test_answers_read_back_are_the_answers_computed() -> None:
    """What the file keeps reads back exactly: floats by their shortest repr, NaN and the
    infinities as strings, state masks as indices."""
    for x in (0.1, 1 / 3, 1e-300, 12345.678901234567, -0.0, math.inf, -math.inf):
        assert W.unnum(json.loads(json.dumps(W.num(x)))) == x
    assert math.isnan(W.unnum(json.loads(json.dumps(W.num(math.nan)))))
    m = np.random.default_rng(0).random(400) < 0.3
    np.testing.assert_array_equal(W.decode_mask(json.loads(json.dumps(W.encode_mask(m)))), m)
    facts = W.Facts()
    calls: list[int] = []
    for _ in range(2):
        got = facts.answer("q", {"a": 1}, lambda: calls.append(1) or math.nan, W.num, W.unnum)
        assert math.isnan(got)
    assert calls == [1] and len(facts.computed) == 1


def test_a_file_of_another_format_or_version_is_not_read(tmp_path: Path) -> None:
    entry = {"question": "progress", "key": {"kind": "extend", "episode": 3}, "answer": 0.5}
    for data in ({"format": W.FORMAT, "version": W.VERSION + 1, "facts": [entry]},
                 {"format": "other", "version": W.VERSION, "facts": [entry]}, "not json"):
        (tmp_path / W.FILE).write_text(data if isinstance(data, str) else json.dumps(data))
        assert W.read([tmp_path]).read == {}
    (tmp_path / W.FILE).write_text(json.dumps({"format": W.FORMAT, "version": W.VERSION, "facts": [entry]}))
    got = W.read([tmp_path]).answer("progress", {"episode": 3, "kind": "extend"}, lambda: 9.0, W.num, W.unnum)
    assert got == 0.5


def test_a_damaged_entry_is_computed_again(tmp_path: Path) -> None:
    entry = {"question": "affected", "key": {"kind": "extend"}, "answer": {"states": [1, 2]}}  # no n_states
    (tmp_path / W.FILE).write_text(json.dumps({"format": W.FORMAT, "version": W.VERSION, "facts": [entry]}))
    facts = W.read([tmp_path])
    got = facts.answer("affected", {"kind": "extend"}, lambda: np.array([True, False]), W.encode_mask, W.decode_mask)
    np.testing.assert_array_equal(got, [True, False])
    assert len(facts.computed) == 1

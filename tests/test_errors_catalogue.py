# ruff: noqa: E501
"""Every message docs/errors.md lists is one a user can meet: each row of its tables has a
case here that produces it (through the CLI where a command line can, else through the
function the CLI calls), and every case names a row of the page."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import CORRIDOR, PAPER_LAYOUT
from typer.testing import CliRunner

from dynrl_cli.cli import app
from dynrl_cli.experiment import lock, parallel, store

REPO = Path(__file__).resolve().parents[1]
ERRORS_MD = REPO / "docs" / "errors.md"


def documented() -> list[str]:
    """The first cell of every table row of docs/errors.md."""
    cells = []
    for line in ERRORS_MD.read_text().splitlines():
        if line.startswith("| `"):
            cells.append(re.split(r"(?<!\\)\|", line)[1].strip())
    return cells


@dataclass
class Ctx:
    tmp: Path
    cfg: Path  # a small valid run config
    done: Path  # a finished run's results folder

    def cli(self, *args: Any) -> str:
        res = CliRunner().invoke(app, [str(a) for a in args])
        assert "Traceback" not in res.output, res.output
        assert res.exit_code in (0, 1), (res.exit_code, res.output)
        return res.output

    def file(self, name: str, data: Any) -> Path:
        p = self.tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
        return p

    def show(self, *sets: str) -> str:
        return self.cli("config", "show", self.cfg, *[a for s in sets for a in ("--set", s)])

    def layout(self, data: Any, *extra: Any) -> str:
        return self.cli("layout", self.file("lay.yaml", data), *extra)

    def sweep(self, spec: dict[str, Any], *extra: Any) -> str:
        self.file("sw/base.yaml", {"name": "b", "episodes": 4, "seeds": [0],
                                   "world": {"layout": str(PAPER_LAYOUT)}})
        return self.cli("sweep", "-c", self.file("sw/s.yaml", {"base": "base.yaml", **spec}),
                        "-o", self.tmp / "swout", "-q", "-w", "1", *extra)

    def copy_done(self, name: str = "copy") -> Path:
        d = self.tmp / name
        shutil.copytree(self.done, d)
        return d

    def table_folder(self, table: pa.Table, config: Any = None) -> Path:
        d = self.tmp / "tf"
        (d / "runs").mkdir(parents=True)
        pq.write_table(table, d / "runs" / "x-s0.parquet")
        if config is not None:
            (d / "config.yaml").write_text(yaml.safe_dump(config))
        return d


def _raised(f: Callable[[], Any]) -> str:
    try:
        f()
    except Exception as exc:  # noqa: BLE001
        return str(exc)
    raise AssertionError("did not raise")


def _failed_future(exc: BaseException) -> Future[Any]:
    f: Future[Any] = Future()
    f.set_exception(exc)
    return f


GOOD_LAYOUT = {**CORRIDOR}


def _layout_with(**kw: Any) -> dict[str, Any]:
    return {**CORRIDOR, **kw}


def _damaged(c: Ctx) -> Path:
    d = c.copy_done("damaged")
    victim = sorted((d / "runs").glob("*.parquet"))[0]
    victim.write_bytes(b"")
    return d


def _locked(c: Ctx) -> str:
    d = c.copy_done("locked")
    with lock.results_lock(d):
        return c.cli("run", "-c", c.cfg, "-o", d, "-q", "--force")


def _full_disk(c: Ctx) -> str:
    import errno

    def write(*a: Any, **k: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    mp = pytest.MonkeyPatch()
    mp.setattr(store.pq, "write_table", write)
    try:
        return c.cli("run", "-c", c.cfg, "-o", c.tmp / "full", "-q")
    finally:
        mp.undo()


def _no_dask(c: Ctx) -> str:
    import sys

    mp = pytest.MonkeyPatch()
    mp.setitem(sys.modules, "distributed", None)
    try:
        return c.sweep({"grid": {"agent.tau": [0.1]}}, "--scheduler", "tcp://127.0.0.1:1")
    finally:
        mp.undo()


def _no_scheduler(c: Ctx) -> str:
    pytest.importorskip("distributed")
    mp = pytest.MonkeyPatch()
    mp.setattr(parallel, "CONNECT_TIMEOUT_S", 0.5)
    try:
        return c.sweep({"grid": {"agent.tau": [0.1]}}, "--scheduler", "tcp://127.0.0.1:1")
    finally:
        mp.undo()


def _dask_task_failed(c: Ctx) -> str:
    class FakeFuture:
        def done(self) -> bool:
            return True

        def result(self) -> None:
            raise RuntimeError("worker lost")

    class FakeQueue:
        def __init__(self, *a: Any, **k: Any) -> None: ...
        def get(self, batch: bool = False) -> list[Any]:
            return []
        def close(self) -> None: ...

    class FakeClient:
        def nthreads(self) -> dict[str, int]:
            return {"w": 1}

        def submit(self, *a: Any, **k: Any) -> FakeFuture:
            return FakeFuture()

        def cancel(self, fs: Any) -> None: ...

        def register_plugin(self, plugin: Any, name: str | None = None) -> None: ...

    import distributed

    mp = pytest.MonkeyPatch()
    mp.setattr(distributed, "Queue", FakeQueue)
    from dynrl_cli.experiment.sweep import load_sweep

    c.sweep({"grid": {"agent.tau": [0.1]}})
    sw = load_sweep(c.tmp / "sw" / "s.yaml")
    try:
        return _raised(lambda: parallel.run_dask(c.tmp / "swout", sw.runs(), lambda *a: None,
                                                 FakeClient()))
    finally:
        mp.undo()


#: Row of docs/errors.md -> a case: it returns what the user sees, and the phrases in it.
CASES: dict[str, Callable[[Ctx], tuple[str, list[str]]]] = {
    "`unknown key` / `unknown key (did you mean KEY?)`":
        lambda c: (c.show("agent.colour=red") + c.show("agent.taus=0.2"),
                   ["agent.colour: unknown key", "agent.taus: unknown key (did you mean agent.tau?)"]),
    "`Input should be greater than X` / `greater than or equal to` / `less than or equal to`":
        lambda c: (c.show("agent.tau=0", "episodes=0", "agent.alpha=2"),
                   ["greater than 0", "greater than or equal to 1", "less than or equal to 1"]),
    "`Input should be 'QL', 'PD', 'DynaQ' or 'DynaQPlus'` (or another list)":
        lambda c: (c.show("agent.method=DQN"), ["Input should be 'QL', 'PD', 'DynaQ' or 'DynaQPlus'"]),
    "`Input should be a valid integer` / `a valid number` / `a valid boolean` / `a valid string`":
        lambda c: (c.show("episodes='30'", "agent.tau=x", "detector.reset_history=maybe", "name=3"),
                   ["episodes: Input should be a valid integer", "agent.tau: Input should be a valid number",
                    "a valid boolean", "name: Input should be a valid string"]),
    "`Input should be a finite number (not .nan or .inf)`":
        lambda c: (c.show("agent.q_init=.nan"), ["agent.q_init: Input should be a finite number (not .nan or .inf)"]),
    "`seeds: seeds must be < 2**63`": lambda c: (c.show(f"seeds=[{2**63}]"), ["seeds: seeds must be < 2**63"]),
    "`name: must be 1 to 100 letters, digits, '.', '_' or '-', ...`":
        lambda c: (c.show("name=a/../../x"), ["name: must be 1 to 100 letters, digits, '.', '_' or '-'"]),
    "`world: substeps is no longer a setting: contact is exact (...); delete world.substeps`":
        lambda c: (c.show("world.substeps=20"), ["world: substeps is no longer a setting: contact is exact",
                                                 "delete world.substeps"]),
    "`Input should be a valid dictionary or instance of ...`":
        lambda c: (c.show("agent=3"), ["Input should be a valid dictionary or instance of"]),
    "`Input should be a valid list`": lambda c: (c.show("seeds=3"), ["seeds: Input should be a valid list"]),
    "`seeds: needs at least one seed` / `seeds must be >= 0` / `seeds must be distinct`":
        lambda c: (c.show("seeds=[]") + c.show("seeds=[-1]") + c.show("seeds=[1,1]"),
                   ["needs at least one seed", "seeds must be >= 0", "seeds must be distinct"]),
    "`detector: ema_short (A) must be smaller than ema_long (B)`":
        lambda c: (c.show("detector.ema_short=30"), ["detector: ema_short (30) must be smaller than ema_long (26)"]),
    "`Field required`": lambda c: (c.layout({"name": "x"}), ["start: Field required"]),
    "`config file not found: FILE`": lambda c: (c.cli("config", "show", c.tmp / "nope.yaml"),
                                                ["config file not found"]),
    "`FILE is not valid YAML at line N: PROBLEM`":
        lambda c: (c.cli("config", "show", c.file("b.yaml", "a: [1\n")), ["b.yaml is not valid YAML at line 2: "]),
    "`FILE is not valid YAML at line N: key 'K' appears twice in one mapping (first at line M)`":
        lambda c: (c.cli("config", "show", c.file("d.yaml", "episodes: 3\nepisodes: 4\n")),
                   ["d.yaml is not valid YAML at line 2: key 'episodes' appears twice in one mapping (first at line 1)"]),
    "`FILE is not valid YAML: its aliases expand to more than 100,000 values`":
        lambda c: (c.cli("config", "show", c.file("l.yaml", "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
            f"{n}: &{n} [{', '.join([f'*{p}'] * 10)}]\n" for p, n in zip("abcde", "bcdef", strict=True)))),
            ["is not valid YAML: its aliases expand to more than 100,000 values"]),
    "`FILE is not valid YAML: nested too deeply`":
        lambda c: (c.cli("config", "show", c.file("n.yaml", "a: " + "[" * 1000 + "]" * 1000)),
                   ["n.yaml is not valid YAML: nested too deeply"]),
    "`FILE is not a text file`": lambda c: (c.cli("config", "show", c.file("bin.yaml", b"\0\1\2\xff")),
                                            ["bin.yaml is not a text file"]),
    "`cannot read FILE: ...`": lambda c: (_raised(lambda: __import__("dynrl_cli.yamlio").yamlio.read_text(
        c.file("plain", "x") / "under-a-file.yaml")), ["cannot read ", "Not a directory"]),
    "`FILE is not a regular file (a FIFO); give a YAML file`": lambda c: (c.cli("config", "show", "/dev/zero"),
                                                                       ["/dev/zero is not a regular file (a device)"]),
    "`FILE must hold a mapping of keys to values`":
        lambda c: (c.cli("config", "show", c.file("list.yaml", "- 1\n")), ["must hold a mapping of keys to values"]),
    "`FILE is empty; write at least one key ...`":
        lambda c: (c.cli("run", "-c", c.file("e.yaml", ""), "-o", c.tmp / "eo"), ["e.yaml is empty; write at least one key"]),
    "`--set 'X': expected KEY=VALUE, e.g. agent.tau=0.2`":
        lambda c: (c.show("agent.tau"), ["--set 'agent.tau': expected KEY=VALUE, e.g. agent.tau=0.2"]),
    "`--set '=X': empty key`": lambda c: (c.show("=3"), ["--set '=3': empty key"]),
    "`--set KEY: value 'V' is not valid YAML`": lambda c: (c.show("agent.tau=[1"),
                                                           ["--set agent.tau: value '[1' is not valid YAML"]),
    "`--set KEY: P is not a section`": lambda c: (c.show("episodes.x=1"), ["--set episodes.x: episodes is not a section"]),
    "`warning: change.start_episode (S) is not before the last episode (L): the environment never changes`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.tmp / "w1", "-q", "--set", "change.start_episode=50",
                         "--set", "episodes=2", "--set", "seeds=[0]"),
                   ["warning: change.start_episode (50) is not before the last episode (1): the environment never changes"]),
    "`warning: the change ends at episode E, after the last episode (L): it is cut short`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.tmp / "w2", "-q", "--set", "change.start_episode=1",
                         "--set", "episodes=3", "--set", "seeds=[0]"),
                   ["warning: the change ends at episode 3, after the last episode (2): it is cut short"]),
    "`--start S / --duration D: episodes must be >= 0`":
        lambda c: (c.cli("layout", PAPER_LAYOUT, "--start", "-1"), ["episodes must be >= 0"]),
    "`the same run key is in more than one of DIR, DIR2`":
        lambda c: (c.cli("plot", c.done, "--control", c.done, "-o", c.tmp / "figs4"), ["the same run key is in more than one of "]),
    "`layout file not found: PATH`": lambda c: (c.cli("layout", c.tmp / "none.yaml"), ["layout file not found: "]),
    "`layout file FILE is not valid YAML ...`": lambda c: (c.layout("a: [1\n"), ["lay.yaml is not valid YAML at line"]),
    "`layout file FILE is not a text file`": lambda c: (c.layout(b"\xff\xfe\0"), ["lay.yaml is not a text file"]),
    "`layout file FILE must hold a mapping (start, goal, walls, ...)`":
        lambda c: (c.layout("[1, 2]\n"), ["must hold a mapping (start, goal, walls, ...)"]),
    "`layout file FILE: KEY: Field required`": lambda c: (c.layout({"name": "x"}), ["lay.yaml: goal: Field required"]),
    "`layout file FILE: KEY: Input should be a finite number (not .nan or .inf)`":
        lambda c: (c.layout(_layout_with(start=[float("nan"), 30.0])),
                   ["lay.yaml: start.0: Input should be a finite number (not .nan or .inf)"]),
    "`layout file FILE: room.width: Input should be less than or equal to 5000`":
        lambda c: (c.layout(_layout_with(room={"width": 1e9, "height": 60.0})),
                   ["lay.yaml: room.width: Input should be less than or equal to 5000"]),
    "`layout file FILE: goal: Value error, goal needs x_min < x_max and y_min < y_max`":
        lambda c: (c.layout(_layout_with(goal={"x_min": 5, "x_max": 1, "y_min": 0, "y_max": 60})),
                   ["goal: Value error, goal needs x_min < x_max and y_min < y_max"]),
    "`WHERE: start (X, Y) is not inside the room (radius R)`":
        lambda c: (c.layout(_layout_with(start=[5.0, 30.0])), ["start (5.0, 30.0) is not inside the room (radius 25.0)"]),
    "`WHERE: start (X, Y) lies inside a wall (needs R mm clearance, has D mm at change progress P)`":
        lambda c: (c.layout(_layout_with(walls=[[[40.0, 0.0], [40.0, 60.0]]])),
                   ["lies inside a wall (needs 25.0 mm clearance, has 10.0 mm at change progress 0.0)"]),
    "`WHERE: goal area ... cannot hold the agent centre`":
        lambda c: (c.layout(_layout_with(goal={"x_min": 290, "x_max": 300, "y_min": 0, "y_max": 60})),
                   ["cannot hold the agent centre"]),
    "`WHERE: the goal cannot be reached before the change` / `after the change`":
        lambda c: (c.layout(_layout_with(walls=[[[150.0, 0.0], [150.0, 60.0]]])) +
                   c.layout(_layout_with(changing_wall={"fixed_end": [150.0, 0.0], "free_end": [150.0, 0.0],
                                                        "final_free_end": [150.0, 60.0]})),
                   ["the goal cannot be reached before the change", "the goal cannot be reached after the change"]),
    "`WHERE: goal_after cannot be reached`":
        lambda c: (c.layout(_layout_with(walls=[[[200.0, 0.0], [200.0, 60.0]]],
                                         goal={"x_min": 100, "x_max": 150, "y_min": 0, "y_max": 60},
                                         goal_after={"x_min": 255, "x_max": 300, "y_min": 0, "y_max": 60})),
                   ["goal_after cannot be reached"]),
    "`layout NAME: change.kind goal needs a goal_after area in the layout`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.tmp / "g", "--set", "change.kind=goal", "--set",
                         f"world.layout={c.file('corr.yaml', CORRIDOR)}"),
                   ["layout corr.yaml: change.kind goal needs a goal_after area in the layout"]),
    "`--radius R: must be in (0, 100] mm`": lambda c: (c.layout(CORRIDOR, "--radius", "0"),
                                                       ["--radius 0.0: must be in (0, 100] mm"]),
    "`--out PATH: needs a picture file name ending in .png ...`":
        lambda c: (c.layout(CORRIDOR, "--out", c.tmp / "x.txt"), ["needs a picture file name ending in .png"]),
    "`--out PATH: is a folder; ...` / `--out PATH: P is a file, not a folder` / `cannot write in P (permission denied)`":
        lambda c: (c.layout(CORRIDOR, "--out", c.tmp) + c.layout(CORRIDOR, "--out", c.cfg / "x.png"),
                   ["is a folder; give a file name such as room.png", "is a file, not a folder"]),
    "`warning: WHERE: walls[i] has zero length; it is no wall`":
        lambda c: (c.layout(_layout_with(walls=[[[5.0, 5.0], [5.0, 5.0]]])), ["walls[0] has zero length; it is no wall"]),
    "`warning: WHERE: walls[i] (X1, Y1) -> (X2, Y2) reaches outside the room ...`":
        lambda c: (c.layout(_layout_with(walls=[[[100.0, 0.0], [100.0, -10.0]]])),
                   ["warning: ", "walls[0] (100.0, 0.0) -> (100.0, -10.0) reaches outside the room"]),
    "`--out DIR exists and is not a folder`": lambda c: (c.cli("run", "-c", c.cfg, "-o", c.cfg), ["exists and is not a folder"]),
    "`DIR holds results of a different config (KEY: OLD there, NEW asked); use another --out, or --force to replace them`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.done, "--set", "episodes=3"),
                   ["holds results of a different config (config.episodes: 4 there, 3 asked); use another --out, "
                    "or --force to replace them"]),
    "`--out PATH: is empty; ...` / `--out PATH: starts with '~', which is not expanded here ...` / `--out PATH: has a name longer than 255 bytes (...)` / `--out PATH: holds a NUL character`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", "") + c.cli("run", "-c", c.cfg, "-o", "~/x") +
                   c.cli("run", "-c", c.cfg, "-o", "x" * 300) + _raised(lambda: __import__("dynrl_cli.config").config.checked_path("a\0b")),
                   ["--out '': is empty", "--out '~/x': starts with '~', which is not expanded here",
                    "has a name longer than 255 bytes", "holds a NUL character"]),
    "`--out DIR is not empty (...) and is not a dynrl results folder (it has no .dynrl-results); ...`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.file("tb/runs/events", "x").parents[1], "--force"),
                   ["tb is not empty (runs) and is not a dynrl results folder (it has no .dynrl-results)"]),
    "`DIR holds results but no config.yaml; use another --out or --force`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", _no_config(c)), ["holds results but no config.yaml"]),
    "`DIR/config.yaml is not valid YAML ...; the folder's config.yaml is damaged: use another --out, or --force to replace its results` / `DIR/config.yaml is damaged (not a mapping): ...`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", _bad_config(c, "a: [1\n"), "-q") +
                   c.cli("run", "-c", c.cfg, "-o", _bad_config(c, "- 1\n", "b2"), "-q"),
                   ["config.yaml is not valid YAML at line", "the folder's config.yaml is damaged: use another --out, "
                    "or --force to replace its results", "config.yaml is damaged (not a mapping)"]),
    "`another dynrl command is writing to DIR; wait for it to finish or use another --out`":
        lambda c: (_locked(c), ["another dynrl command is writing to", "wait for it to finish or use another --out"]),
    "`cannot write PATH: Permission denied (check the folder's permissions, or use another --out)` / `cannot create PATH: ...`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.cfg / "sub", "-q") +
                   parallel_free(lambda: __import__("dynrl_cli.experiment.store").experiment.store.os_error(
                       PermissionError(13, "Permission denied", "F"))),
                   ["error: cannot create ", "cannot write F: Permission denied (check the folder's permissions, "
                    "or use another --out)"]),
    "`no space left on the device while writing PATH; finished runs are saved: free some space and run the same command to resume`":
        lambda c: (_full_disk(c), ["no space left on the device while writing ", "; finished runs are saved: free some "
                                   "space and run the same command to resume"]),
    "`cannot read the results in DIR: DIR/runs/KEY.parquet is damaged (...); delete it and run the same command again to recompute it`":
        lambda c: (c.cli("findings", _damaged(c)), ["cannot read the results in ", ".parquet is damaged (",
                                                   "delete it and run the same command again to recompute it"]),
    "`N of M runs already in DIR` (not an error)":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.copy_done("again"), "-q"), ["2 of 2 runs already in "]),
    "`note: DIR/runs/KEY.parquet was damaged (WHY); it is recomputed` (not an error)":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", _damaged(c), "-q") + c.cli("run", "-c", c.cfg, "-o", _damaged_npz(c), "-q"),
                   ["note: ", ".parquet was damaged (empty file); it is recomputed",
                    ".parquet was damaged (its snapshot file is damaged ("]),
    "`interrupted; N of M runs are saved in DIR, run the same command to resume` / `terminated; ...`":
        lambda c: (_interrupt(c), ["interrupted; 0 of 2 runs are saved in ", ", run the same command to resume"]),
    "`FILE: base: file not found: PATH`": lambda c: (c.cli("sweep", "-c", c.file("sb.yaml", {"base": "nope.yaml"})),
                                                     ["sb.yaml: base: file not found: "]),
    "`FILE: grid.KEY: unknown key (SECTION has: ...)`": lambda c: (c.sweep({"grid": {"agent.colour": [1]}}),
                                                                   ["grid.agent.colour: unknown key (agent has: "]),
    "`FILE: KEY: unknown key (a run setting: put it under set:, ...)`":
        lambda c: (c.sweep({"episodes": 5, "grid": {"agent.tau": [0.1]}}),
                   ["episodes: unknown key (a run setting: put it under set:, as set: {episodes: ...})"]),
    "`FILE: grid.KEY: is a section; name one of its keys (...)`": lambda c: (c.sweep({"grid": {"agent": [1]}}),
                                                                             ["grid.agent: is a section; name one of its keys"]),
    "`FILE: grid.KEY: needs a list of values, e.g. [a, b]` / `needs at least one value`":
        lambda c: (c.sweep({"grid": {"agent.tau": 0.1}}) + c.sweep({"grid": {"agent.tau": []}}),
                   ["grid.agent.tau: needs a list of values, e.g. [a, b]", "grid.agent.tau: needs at least one value"]),
    "`FILE: grid.seeds: seeds are not a grid key; ...` / `name is a label, not a parameter`":
        lambda c: (c.sweep({"grid": {"seeds": [1]}}) + c.sweep({"grid": {"name": ["a"]}}),
                   ["grid.seeds: seeds are not a grid key", "name is a label, not a parameter"]),
    "`FILE: set.KEY: KEY is also in the grid; set it in one place`":
        lambda c: (c.sweep({"grid": {"agent.tau": [0.1]}, "set": {"agent.tau": 0.2}}),
                   ["set.agent.tau: agent.tau is also in the grid; set it in one place"]),
    "`--set KEY: KEY is swept by the grid of FILE; remove it from the grid or from --set`":
        lambda c: (c.sweep({"grid": {"agent.tau": [0.1]}}, "--set", "agent.tau=0.3"),
                   ["--set agent.tau: agent.tau is swept by the grid of ", "remove it from the grid or from --set"]),
    "`FILE: grid.KEY[i]: ...` / `FILE: grid point (...): ...`":
        lambda c: (c.sweep({"grid": {"agent.tau": [0.1, -1]}}) +
                   c.sweep({"grid": {"detector.ema_short": [12, 20], "detector.ema_long": [26, 15]}}),
                   ["grid.agent.tau[1]: Input should be greater than 0", "grid point (detector.ema_long=15, detector.ema_short=20): "
                    "detector: ema_short (20) must be smaller than ema_long (15)"]),
    "`FILE: the sweep is named by its file's stem 'S', which must be ...; give the sweep a name: key`":
        lambda c: (c.cli("sweep", "-c", c.file("...yaml", {"base": "x.yaml"})),
                   ["...yaml: the sweep is named by its file's stem '..', which must be 1 to 100", "give the sweep a name: key"]),
    "`FILE: variants: variant 'V': a variant name must not be empty or blank` / `must be at most 100 characters (it names figure files)` / `must not hold control characters`":
        lambda c: (c.sweep({"variants": {"": {"agent.tau": 0.2}}}) + c.sweep({"variants": {"v" * 101: {"agent.tau": 0.2}}}) +
                   c.sweep({"variants": {"a\tb": {"agent.tau": 0.2}}}),
                   ["variants: variant '': a variant name must not be empty or blank",
                    "must be at most 100 characters (it names figure files)", "must not hold control characters"]),
    "`FILE: grid points (A) and (B) are the same experiment; remove the repeated value`":
        lambda c: (c.sweep({"grid": {"agent.tau": [1, 1.0]}}), ["are the same experiment; remove the repeated value"]),
    "`--scheduler ADDRESS: not a scheduler address (...), e.g. tcp://10.0.0.5:8786`":
        lambda c: (c.sweep({"grid": {"agent.tau": [0.1]}}, "--scheduler", "tcp://h:x"),
                   ["--scheduler 'tcp://h:x': not a scheduler address (expected [tcp://]HOST:PORT), e.g. tcp://10.0.0.5:8786"]),
    "`--scheduler needs Dask: pip install 'dask[distributed]'`": lambda c: (_no_dask(c), ["--scheduler needs Dask: pip install 'dask[distributed]'"]),
    "`cannot reach the Dask scheduler at ADDRESS (waited 10 s): ...`":
        lambda c: (_no_scheduler(c), ["cannot reach the Dask scheduler at tcp://127.0.0.1:1 (waited 0.5 s): "]),
    "`results folder DIR is not visible on worker host H; it must be on a filesystem shared by all workers`":
        lambda c: (_raised(lambda: parallel.run_task(str(c.tmp / "nowhere"), [])),
                   ["is not visible on worker host ", "; it must be on a filesystem shared by all workers"]),
    "`a worker process died (out of memory, or killed); finished runs are saved, run the same command to resume`":
        lambda c: (_raised(lambda: parallel._task_result(_failed_future(BrokenProcessPool("x")))),
                   ["a worker process died (out of memory, or killed); finished runs are saved, run the same command to resume"]),
    "`a run task failed: ...; finished runs are saved (use --workers 1 to see the full traceback)`":
        lambda c: (_raised(lambda: parallel._task_result(_failed_future(ValueError("bad")))),
                   ["a run task failed: ValueError: bad; finished runs are saved (use --workers 1 to see the full traceback)"]),
    "`a run task failed on the cluster: ...; finished runs are saved, run the same command to resume`":
        lambda c: (_dask_task_failed(c), ["a run task failed on the cluster: RuntimeError: worker lost; finished runs "
                                          "are saved, run the same command to resume"]),
    "`results folder not found: DIR` / `DIR is not a folder`":
        lambda c: (c.cli("plot", c.tmp / "none") + _raised(lambda: __import__("dynrl_cli.analysis.report").analysis.report.load_results(c.cfg)),
                   ["results folder not found: ", "is not a folder"]),
    "`no results in DIR (expected DIR/runs/*.parquet from dynrl run)`":
        lambda c: (c.cli("plot", c.tmp), ["no results in ", "(expected ", "*.parquet from dynrl run)"]),
    "`no results in DIR (the run files hold no episodes)`":
        lambda c: (c.cli("plot", c.table_folder(pq.read_table(_first_run(c)).slice(0, 0))),
                   ["(the run files hold no episodes)"]),
    "`cannot read the results in DIR: ...`": lambda c: (c.cli("plot", _damaged(c)), ["cannot read the results in "]),
    "`results in DIR lack column(s) ...; were they written by dynrl run?`":
        lambda c: (c.cli("plot", c.table_folder(pa.table({"x": [1]}))), ["lack column(s) ", "; were they written by dynrl run?"]),
    "`layout file PATH named in DIR/config.yaml not found (copy it next to the results)`":
        lambda c: (c.cli("plot", _moved_layout(c), "-o", c.tmp / "figs"),
                   ["named in ", "config.yaml not found (copy it next to the results)"]),
    "`--param ITEM: expected metric.NAME=VALUE or classify.NAME=VALUE` / `--param KEY: unknown; known: ...` / `--param KEY: V is not a T`":
        lambda c: (c.cli("plot", c.done, "-p", "x") + c.cli("plot", c.done, "-p", "metric.zz=1") +
                   c.cli("plot", c.done, "-p", "metric.tol=abc"),
                   ["--param 'x': expected metric.NAME=VALUE or classify.NAME=VALUE", "--param metric.zz: unknown; known: ",
                    "--param metric.tol: 'abc' is not a "]),
    "`--param KEY: must be a finite number (got 'nan')` / `--param ITEMS: seed must be in [0, 2**63 - 1]` / `n_boot and band_boot must be <= 1,000,000`":
        lambda c: (c.cli("plot", c.done, "-p", "metric.tol=nan") + c.cli("plot", c.done, "-p", "metric.seed=-1") +
                   c.cli("plot", c.done, "-p", "metric.n_boot=2000000"),
                   ["--param metric.tol: must be a finite number (got 'nan')",
                    "--param metric.seed=-1: seed must be in [0, 2**63 - 1]", "n_boot and band_boot must be <= 1,000,000"]),
    "`DIR/snapshots/KEY.npz is damaged (...); delete it and run the same command again to recompute its run`":
        lambda c: (c.cli("plot", _damaged_npz(c), "-o", c.tmp / "npzfigs", "--dpi", "20"),
                   [".npz is damaged (", "delete it and run the same command again to recompute its run"]),
    "`no space left on the device while writing PATH: free some space and run the same command again`":
        lambda c: (_full_disk_plot(c), ["no space left on the device while writing ",
                                        ": free some space and run the same command again"]),
    "`cannot create FIGDIR: ...`": lambda c: (c.cli("plot", c.done, "-o", c.cfg / "figs"), ["cannot create "]),
    "`cannot write in FIGDIR: permission denied (give another --out)`": lambda c: (_ro_figs(c), [
        "cannot write in ", ": permission denied (give another --out)"]),
    "`warning: N of M groups have fewer than 5 runs (down to K): their bootstrap intervals say little; use more seeds` (`dynrl plot`)":
        lambda c: (c.cli("plot", c.done, "-o", c.tmp / "figs3"), ["groups have fewer than 5 runs (down to "]),
    "`note: ...` (not an error)": lambda c: (c.cli("plot", c.done, "-o", c.tmp / "figs2"),
                                            ["note: no QL runs: its steps figure is not drawn"]),
    "`results folder not found: DIR`": lambda c: (c.cli("findings", c.tmp / "none"), ["results folder not found: "]),
    "`no results under DIR/runs`": lambda c: (c.cli("findings", c.tmp), ["no results under "]),
    "`results lack the columns [...]`": lambda c: (c.cli("findings", c.table_folder(pa.table({"x": [1]}))),
                                                  ["results lack the columns ['change_duration'"]),
    "`--by COL: no such column (have: ...)`": lambda c: (c.cli("findings", c.done, "--by", "zz"),
                                                         ["--by zz: no such column (have: "]),
    "`results folder DIR is given twice (...)` / `the same run KEY is in more than one of DIR, DIR2: each run must be read once (is one folder a copy of the other?)`":
        lambda c: (c.cli("findings", c.done, c.done) + c.cli("findings", c.done, c.copy_done("twin")),
                   ["is given twice (as ", "is in more than one of ", "each run must be read once (is one folder a copy of the other?)"]),
    "`--out PATH: is a folder; give a file name such as matrix.csv` / `--out PATH: P is a file, not a folder` / `--out PATH: cannot write in P (permission denied or a read-only file system)`":
        lambda c: (c.cli("findings", c.done, "--out", c.tmp) + c.cli("findings", c.done, "--out", c.cfg / "m.csv") +
                   _ro_findings(c),
                   ["is a folder; give a file name such as matrix.csv", "is a file, not a folder",
                    "cannot write in ", "(permission denied or a read-only file system)"]),
    "`warning: numba's cache folder is not private (WHY): its code is not loaded; compiling into a fresh private folder, DIR, this time`":
        lambda c: (_planted_cache(c), ["warning: numba's cache folder is not private (", "is writable by group): its code "
                                       "is not loaded; compiling into a fresh private folder, "]),
    "`overrides['KEY']: a set has no order; give a list` / `overrides['KEY']: T is not a config value; ...`":
        lambda c: (_raised(lambda: __import__("dynrl_cli.api").api.load_config(c.cfg, {"seeds": {1}})) +
                   _raised(lambda: __import__("dynrl_cli.api").api.load_config(c.cfg, {"agent.tau": object()})),
                   ["overrides['seeds']: a set has no order; give a list", "overrides['agent.tau']: object is not a config value"]),
    "`record.snapshot_episodes: List should have at most 10000 items` / `record.snapshot_episodes: N snapshots of S states for R runs at once need X GB of memory (at most 1 GB); save fewer snapshots`":
        lambda c: (c.cli("run", "-c", c.cfg, "-o", c.tmp / "snap", "--set", f"record.snapshot_episodes={list(range(10001))}") +
                   c.cli("run", "-c", c.cfg, "-o", c.tmp / "snap", "--set", "seeds=[0,1,2,3,4,5,6,7]", "--set", "episodes=5000",
                         "--set", f"record.snapshot_episodes={list(range(5000))}"),
                   ["record.snapshot_episodes: List should have at most 10000 items",
                    "record.snapshot_episodes: 5,000 snapshots of 400 states for 8 runs at once need 1.1 GB of memory "
                    "(at most 1 GB); save fewer snapshots"]),
    "`--set KEY: SECTION: unknown key (did you mean S?)`":
        lambda c: (c.show("agnet.tau=0.2"), ["--set agnet.tau: agnet: unknown key (did you mean agent?)"]),
}


def parallel_free(f: Callable[[], str]) -> str:
    return f()


def _first_run(c: Ctx) -> Path:
    return sorted((c.done / "runs").glob("*.parquet"))[0]


def _no_config(c: Ctx) -> Path:
    d = c.copy_done("nocfg")
    (d / "config.yaml").unlink()
    return d


def _bad_config(c: Ctx, text: str, name: str = "badcfg") -> Path:
    d = c.copy_done(name)
    (d / "config.yaml").write_text(text)
    return d


def _moved_layout(c: Ctx) -> Path:
    d = c.copy_done("moved")
    saved = yaml.safe_load((d / "config.yaml").read_text())
    saved["config"]["world"]["layout"] = str(c.tmp / "gone" / "room.yaml")
    (d / "config.yaml").write_text(yaml.safe_dump(saved))
    return d


def _damaged_npz(c: Ctx) -> Path:
    d = c.copy_done(f"npz{len(list(c.tmp.glob('npz*')))}")
    victim = sorted((d / "snapshots").glob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:30])
    return d


def _full_disk_plot(c: Ctx) -> str:
    import errno

    from dynrl_cli.experiment import store as st

    def write(*a: Any, **k: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    mp = pytest.MonkeyPatch()
    mp.setattr(st, "_atomic_write", write)
    try:
        return c.cli("plot", c.done, "-o", c.tmp / "fullfigs", "--dpi", "20")
    finally:
        mp.undo()


def _ro_findings(c: Ctx) -> str:
    import os

    ro = c.tmp / "ro"
    ro.mkdir()
    real = os.access
    mp = pytest.MonkeyPatch()
    mp.setattr(os, "access", lambda p, mode: False if Path(p) == ro and mode & os.W_OK else real(p, mode))
    try:
        return c.cli("findings", c.done, "--out", ro / "m.csv")
    finally:
        mp.undo()


def _planted_cache(c: Ctx) -> str:
    import os
    import subprocess
    import sys

    from dynrl_cli import _jitcache

    fp = c.tmp / "xdg" / "dynrl" / "numba" / _jitcache.fingerprint()
    fp.mkdir(parents=True)
    fp.chmod(0o777)
    env = {**os.environ, "XDG_CACHE_HOME": str(c.tmp / "xdg"), "PYTHONPATH": str(REPO)}
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, "-c", "import dynrl_cli"], env=env, capture_output=True,
                          text=True, timeout=60).stderr


def _ro_figs(c: Ctx) -> str:
    import os

    figs = c.tmp / "rofigs"
    figs.mkdir()
    real = os.access
    mp = pytest.MonkeyPatch()
    mp.setattr(os, "access", lambda p, mode: False if Path(p) == figs and mode & os.W_OK else real(p, mode))
    try:
        return c.cli("plot", c.done, "-o", figs)
    finally:
        mp.undo()


def _interrupt(c: Ctx) -> str:
    from dynrl_cli.experiment import runner

    def stop(*a: Any, **k: Any) -> None:
        raise KeyboardInterrupt

    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "execute", stop)
    try:
        res = CliRunner().invoke(app, ["run", "-c", str(c.cfg), "-o", str(c.tmp / "int"), "-q"])
    finally:
        mp.undo()
    assert res.exit_code == 130, res.output
    return res.output


@pytest.fixture(scope="module")
def done_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("catalogue")
    cfg = folder / "c.yaml"
    cfg.write_text(yaml.safe_dump({"name": "c", "episodes": 4, "seeds": [0, 1], "max_steps": 2000,
                                   "change": {"start_episode": 1, "duration_episodes": 2},
                                   "world": {"layout": str(PAPER_LAYOUT)}}))
    out = folder / "done"
    res = CliRunner().invoke(app, ["run", "-c", str(cfg), "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return cfg, out


def test_every_documented_message_has_a_case() -> None:
    docs = documented()
    assert set(docs) == set(CASES), (sorted(set(docs) - set(CASES)), sorted(set(CASES) - set(docs)))


@pytest.mark.parametrize("row", list(CASES))
def test_the_documented_message_is_reachable(row: str, tmp_path: Path, done_folder: tuple[Path, Path]) -> None:
    ctx = Ctx(tmp_path, *done_folder)
    out, phrases = CASES[row](ctx)
    for phrase in phrases:
        assert phrase in out, f"{row}: {phrase!r} not in {out!r}"
    if row.startswith("`warning") or "(not an error)" in row:
        return
    lines = [ln for ln in out.splitlines() if ln.strip()]
    if out and lines and lines[0].startswith(("error:", "warning:", "note:")):
        assert all(ln.startswith(("error:", "warning:", "note:", "interrupted", "terminated")) or
                   not ln.startswith(" ") for ln in lines), out
    assert json.dumps(out)  # printable

"""Sweeps: one base run config, a grid of dotted keys, and seeds -> many runs, one table.

A sweep file names a base run config (relative to the sweep file) and a grid::

    name: paper
    base: pd.yaml
    grid:
      agent.method: [QL, PD]
      change.start_episode: [50, 500, 1500]
    seeds: [0, 1, 2]          # optional: replaces the base's seeds
    set:                      # optional: fixed overrides of the base
      episodes: 5000

The runs are the cross product of the grid's values times the seeds. Every grid point
is validated before anything runs; error messages name the sweep file and the grid
entry (``sweep.yaml: grid.agent.tau[2]: ...``). Results go to one folder laid out as
for ``dynrl run`` (see :mod:`dynrl_cli.experiment.store`), with each swept key as an
extra column named by its dotted path, and a manifest of the finished runs.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field, ValidationError, field_validator

from dynrl_cli._version import __version__
from dynrl_cli.config import (
    ConfigError,
    RunConfig,
    _Model,
    apply_overrides,
    flatten,
    format_validation_error,
    get_dotted,
    name_problem,
    read_yaml,
    set_dotted,
    validate_run_config,
)
from dynrl_cli.experiment import lock, runner, store
from dynrl_cli.experiment.parallel import SweepError
from dynrl_cli.yamlio import show

__all__ = ["Sweep", "SweepError", "SweepFile", "SweepPoint", "check_dir", "load_sweep", "run_sweep"]

#: Keys a grid may not sweep, with the reason shown to the user.
_NOT_SWEEPABLE = {
    "seeds": "seeds are not a grid key; list them under seeds: (every grid point runs every seed)",
    "name": "name is a label, not a parameter; it cannot be swept",
}


class SweepFile(_Model):
    """The schema of a sweep YAML file."""

    name: str | None = Field(None, description="Label of the sweep; default: the file's stem.")
    base: str = Field(description="Run config YAML the sweep starts from, relative to the sweep file.")
    grid: dict[str, Any] = Field(default_factory=dict,
                                 description="Dotted config key -> list of values to sweep.")
    seeds: list[int] | None = Field(None, description="Seeds of every grid point; default: the base's.")
    fixed: dict[str, Any] = Field(default_factory=dict, alias="set",
                                  description="Dotted config key -> value, applied to the base.")
    @field_validator("name")
    @classmethod
    def _name(cls, v: str | None) -> str | None:
        problem = None if v is None else name_problem(v)
        if problem:
            raise ValueError(problem)
        return v

    variants: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="Named sets of dotted overrides, crossed with the grid; the name is the "
                    "table's `variant` column. For axes that are not a cross product, e.g. "
                    "`none: {agent.method: QL}` next to `adwin: {detector.kind: adwin}`.")


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: the swept values (validated) and its prepared config."""

    values: tuple[tuple[str, Any], ...]
    prepared: runner.PreparedConfig

    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.values)


@dataclass(frozen=True)
class Sweep:
    """A loaded, fully validated sweep."""

    path: Path
    name: str
    contents: dict[str, Any]
    overrides: tuple[str, ...]
    base: runner.PreparedConfig
    keys: tuple[str, ...]
    points: tuple[SweepPoint, ...]

    def runs(self) -> list[runner.PreparedRun]:
        """Every run of the sweep: grid points in cross-product order, then seeds."""
        return [r for p in self.points for r in p.prepared.runs()]

    def values_of(self, key: str) -> list[Any]:
        """The validated values of a swept key, in grid order."""
        out: list[Any] = []
        for p in self.points:
            v = dict(p.values)[key]
            if v not in out:
                out.append(v)
        return out

    @property
    def hash(self) -> str:
        """A short hash of the set of runs (point configs and seeds)."""
        blob = json.dumps(sorted((p.prepared.hash, p.prepared.cfg.seeds) for p in self.points))
        return hashlib.sha256(blob.encode()).hexdigest()[:12]

    def saved(self) -> dict[str, Any]:
        """What ``DIR/config.yaml`` holds: the sweep file, the resolved base, the points."""
        return {
            "dynrl_version": __version__,
            "sweep_hash": self.hash,
            "sweep": {"name": self.name, "contents": self.contents, "overrides": list(self.overrides)},
            "base": self.base.resolved(),
            "grid": {k: self.values_of(k) for k in self.keys},
            "points": [{"config_hash": p.prepared.hash, **dict(p.values)} for p in self.points],
        }


# ---------------------------------------------------------------------------------------
# Loading and validation


def key_problem(key: str) -> str | None:
    """Why ``key`` is not a settable leaf of :class:`RunConfig`, or None when it is."""
    model: type[BaseModel] = RunConfig
    parts = key.split(".")
    for i, part in enumerate(parts):
        fields = model.model_fields
        where = ".".join(parts[:i]) or "the top level"
        if part not in fields:
            return f"unknown key ({where} has: {', '.join(fields)})"
        ann = fields[part].annotation
        section = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        last = i == len(parts) - 1
        if section is not None and last:
            keys = ", ".join(f"{key}.{f}" for f in section.model_fields)
            return f"is a section; name one of its keys ({keys})"
        if section is None and not last:
            return f"{'.'.join(parts[: i + 1])} is a value, not a section"
        if section is not None:
            model = section
    return None


def _overlaps(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _errors(exc: ValidationError, where: str, key: str | None = None) -> str:
    """Pydantic errors as one line each (values cut short); the location is dropped when
    it is ``key``."""
    return format_validation_error(exc, where, key)


def load_sweep(path: str | Path, overrides: Sequence[str] = ()) -> Sweep:
    """Read a sweep file, apply ``--set`` overrides to its base, validate every grid point.

    Raises:
        ConfigError: naming the file and the entry, for any problem in the sweep file, its
            base, the overrides or a grid point.
        LayoutError: when a point's layout cannot be used.
    """
    p = Path(path)
    raw = read_yaml(p)
    try:
        spec = SweepFile.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(p))) from None
    grid = flatten(spec.grid)
    fixed = flatten(spec.fixed)
    _check_grid(p, grid)
    variants = {name: flatten(v) for name, v in spec.variants.items()}
    for vname, vset in variants.items():
        for key in vset:
            _check_override(p, f"variants.{vname}.{key}", key, grid)
    for key in fixed:
        _check_override(p, f"set.{key}", key, grid)
    for item in overrides:
        key = item.split("=", 1)[0].strip()
        clash = next((g for g in grid if "=" in item and _overlaps(key, g)), None)
        if clash:
            raise ConfigError(f"--set {key}: {clash} is swept by the grid of {p}; "
                              "remove it from the grid or from --set")

    base_path = (p.parent / spec.base).resolve()
    if not base_path.is_file():
        raise ConfigError(f"{p}: base: file not found: {base_path}")
    data = read_yaml(base_path)
    for key, value in fixed.items():
        set_dotted(data, key, value, where=f"{p}: set")
    if spec.seeds is not None:
        data["seeds"] = list(spec.seeds)
    data = apply_overrides(data, list(overrides))
    where = f"{p}: base {spec.base}" + (" with --set" if overrides else "")
    base_cfg = validate_run_config(data, where)
    base = runner.prepare(base_cfg, base_path.parent)

    keys = tuple(grid)
    for key in keys:  # each value on its own first: the clearest message for a bad value
        for i, value in enumerate(grid[key]):
            d = copy.deepcopy(data)
            set_dotted(d, key, value)
            try:
                RunConfig.model_validate(d)
            except ValidationError as exc:
                raise ConfigError(_errors(exc, f"{p}: grid.{key}[{i}]", key)) from None

    points: list[SweepPoint] = []
    seen: dict[str, str] = {}
    for (vname, vset), combo in itertools.product(list(variants.items()) or [("", {})],
                                                  itertools.product(*(grid[k] for k in keys))):
        d = copy.deepcopy(data)
        for key, value in vset.items():
            set_dotted(d, key, value)
        for key, value in zip(keys, combo, strict=True):
            set_dotted(d, key, value)
        label = ", ".join(f"{k}={show(v)}" for k, v in zip(keys, combo, strict=True))
        if vname:
            label = f"variant={vname}" + (", " + label if label else "")
        try:
            cfg = RunConfig.model_validate(d)
        except ValidationError as exc:
            raise ConfigError(_errors(exc, f"{p}: grid point ({label})")) from None
        dumped = cfg.model_dump(mode="json")
        values = tuple((k, get_dotted(dumped, k)) for k in keys)
        if vname:
            values = (("variant", vname), *values)
        prep = runner.prepare(cfg, base_path.parent, columns=values)
        if prep.hash in seen:
            raise ConfigError(f"{p}: grid points ({seen[prep.hash]}) and ({label}) are the same "
                              "experiment; remove the repeated value")
        seen[prep.hash] = label
        points.append(SweepPoint(values, prep))
    name = spec.name or p.stem
    all_keys = (("variant",) if variants else ()) + keys
    return Sweep(p, name, raw, tuple(overrides), base, all_keys, tuple(points))


def _check_override(p: Path, where: str, key: str, grid: dict[str, Any]) -> None:
    """A fixed override (``set:`` or a variant's) must name a settable key outside the grid."""
    why = "seeds go under the top-level seeds: key" if key == "seeds" else key_problem(key)
    if why:
        raise ConfigError(f"{p}: {where}: {why}")
    clash = next((g for g in grid if _overlaps(key, g)), None)
    if clash:
        raise ConfigError(f"{p}: {where}: {clash} is also in the grid; set it in one place")


def _check_grid(p: Path, grid: dict[str, Any]) -> None:
    for key, values in grid.items():
        why = _NOT_SWEEPABLE.get(key) or key_problem(key)
        if why:
            raise ConfigError(f"{p}: grid.{key}: {why}")
        if not isinstance(values, list):
            raise ConfigError(f"{p}: grid.{key}: needs a list of values, e.g. [a, b] (got {show(values)})")
        if not values:
            raise ConfigError(f"{p}: grid.{key}: needs at least one value")


# ---------------------------------------------------------------------------------------
# Running


def check_dir(out: Path, sw: Sweep, force: bool) -> None:
    """Refuse an ``out`` that holds results of another config (unless ``force``); writes nothing.

    Raises:
        ResultsDirError: naming the folder and what to do.
    """
    store.check_results_dir(out, sw.saved(), force)


Progress = Callable[[int, int, int], None]
Backend = Callable[[Path, list[runner.PreparedRun], Progress], None]


def run_sweep(sw: Sweep, out: Path, backend: Backend, force: bool = False,
              on_progress: Progress | None = None,
              on_todo: Callable[[list[runner.PreparedRun]], None] | None = None,
              on_note: Callable[[str], None] | None = None) -> list[runner.PreparedRun]:
    """Run the runs of ``sw`` not yet complete in ``out``; resume what a killed sweep left.

    ``backend(out, runs, on_progress)`` executes the runs and writes each one as it
    finishes (see :mod:`dynrl_cli.experiment.parallel`). ``on_todo(runs)`` is told the
    runs still to do before they start; ``on_note(text)`` of each damaged result file
    found (it is deleted and recomputed). The manifest is rebuilt while runs finish and
    at the end. With ``force``, results of another config in ``out`` are deleted first.

    Returns:
        The runs that were executed.

    Raises:
        ResultsDirError: when ``out`` holds results of another config and not ``force``.
        SweepError: when another sweep holds ``out``, or the backend fails.
    """
    out = out.resolve()
    runs = sw.runs()
    try:
        with store.open_results(out, sw.saved(), force, {r.key: r.spec.episodes for r in runs}) as opened:
            for key, why in sorted(opened.damaged.items()):
                if on_note is not None:
                    on_note(f"{store.run_path(out, key)} was damaged ({why}); it is recomputed")
            todo = [r for r in runs if r.key not in opened.done]
            if on_todo is not None:
                on_todo(todo)
            store.rebuild_manifest(out)
            last = time.monotonic()

            def progress(steps: int, episodes: int, runs: int) -> None:
                nonlocal last
                if on_progress is not None:
                    on_progress(steps, episodes, runs)
                if runs and time.monotonic() - last > 2.0:
                    store.rebuild_manifest(out)
                    last = time.monotonic()

            try:
                if todo:
                    backend(out, todo, progress)
            finally:
                store.rebuild_manifest(out)
    except lock.LockedError as exc:
        raise SweepError(str(exc)) from None
    return todo


def default_workers() -> int:
    return os.cpu_count() or 1

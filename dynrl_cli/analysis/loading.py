"""Opening a results folder: its run index (one row per run, from the Parquet footers,
:mod:`dynrl_cli.analysis.results`), config and layout, and each run's detector, hold and
layout. The per-episode curves are read later, group by group (:meth:`Results.curves`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.analysis import worldfacts
from dynrl_cli.analysis.common import ALIASES, DEFAULT_LAYOUT, MAYBE_REDUNDANT, REQUIRED, ResultsError, _fmt
from dynrl_cli.world.layout import Layout

#: Per-episode columns read for a group, and their dtypes.
CURVES = ("steps", "detections", "truncated", "entropy")
CURVE_DTYPES: dict[str, Any] = {"steps": np.float64, "detections": np.float64, "truncated": bool,
                                "entropy": np.float64}


@dataclass
class Results:
    """A results directory opened: its runs indexed, no curve read yet."""

    path: Path
    columns: dict[str, np.ndarray]
    """Per run (not per episode): each constant column of the run files, in run-key order."""
    config: dict[str, Any]
    layout: Layout
    layout_path: Path
    world: dict[str, Any]
    extras: list[str]
    notes: list[str] = field(default_factory=list)
    run_detector: dict[str, str] = field(default_factory=dict)
    """Detector of each run (``"none"`` for QL), by run key."""
    run_hold: dict[str, int] = field(default_factory=dict)
    """``change.hold_episodes`` of each run (used by retract), by run key."""
    run_layout: dict[str, Path] = field(default_factory=dict)
    """The layout of each run whose layout is not the results' one (a sweep over
    ``world.layout``), by run key."""
    run_codes: np.ndarray | None = None
    """Per row, the index of its run key in :attr:`run_names` (int32)."""
    run_names: list[str] = field(default_factory=list)
    """The distinct run keys, sorted."""
    run_file: dict[str, str] = field(default_factory=dict)
    """The Parquet file of each run, by run key."""
    run_episodes: dict[str, int] = field(default_factory=dict)
    """The number of episodes (rows) of each run, by run key."""
    run_folder: dict[str, Path] = field(default_factory=dict)
    """The results folder of each run (its snapshots are there), by run key."""
    controls: list[Path] = field(default_factory=list)
    """The other folders read with :attr:`path` (``--control``)."""
    facts: worldfacts.Facts = field(default_factory=worldfacts.Facts)
    """What the analysis needs of the world, read from the folders' ``facts.json``
    (:mod:`dynrl_cli.analysis.worldfacts`)."""
    _affected: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _layouts: dict[str, Layout] = field(default_factory=dict, repr=False)
    _paths: dict[str, tuple[float, float, float]] = field(default_factory=dict, repr=False)

    @property
    def step_mm(self) -> float:
        return float(self.world.get("step_mm", 25.0))

    @property
    def radius(self) -> float:
        return float(self.world.get("agent_radius_mm", 25.0))

    @cached_property
    def optimal_mm(self) -> tuple[float, float]:
        """Shortest path lengths of the agent centre before and after the wall's change, mm."""
        return self._lengths(None)[:2]

    def layout_of(self, layout_path: Path | None = None) -> Layout:
        """The layout at ``layout_path`` (a run's own, see :attr:`run_layout`), loaded once;
        the results' layout for None."""
        if layout_path is None:
            return self.layout
        key = str(layout_path)
        if key not in self._layouts:
            from dynrl_cli.world.layout import load_layout

            self._layouts[key] = load_layout(layout_path)
        return self._layouts[key]

    def _lengths(self, layout_path: Path | None) -> tuple[float, float, float]:
        """Shortest paths (mm) with the initial wall, the final wall, and to ``goal_after``."""
        key = str(layout_path or "")
        if key not in self._paths:
            lay, r = self.layout_of(layout_path), self.radius

            def compute() -> tuple[float, float, float]:
                from dynrl_cli.analysis.reference import path_length

                return (path_length(lay, 0.0, r), path_length(lay, 1.0, r), path_length(lay, 0.0, r, goal_after=True))

            self._paths[key] = self.facts.answer(
                "lengths", {"layout": self.facts.layout(lay), "radius_mm": worldfacts.num(r)}, compute,
                lambda v: {"start_mm": worldfacts.num(v[0]), "final_mm": worldfacts.num(v[1]),
                           "goal_after_mm": worldfacts.num(v[2])},
                lambda a: (worldfacts.unnum(a["start_mm"]), worldfacts.unnum(a["final_mm"]),
                           worldfacts.unnum(a["goal_after_mm"])))
        return self._paths[key]

    def optimal_lengths(self, kind: str, layout_path: Path | None = None) -> tuple[float, float]:
        """Shortest path lengths (mm) before and after a change of this kind (for retract:
        while the wall is extended; for none: the room as it is; NaN after a goal change in
        a layout without ``goal_after``)."""
        before, after, goal = self._lengths(layout_path)
        if kind == "goal":
            return before, goal
        if kind == "none":
            return before, before
        return before, after

    def affected(self, kind: str, layout_path: Path | None = None) -> np.ndarray:
        """(S,) bool, the ground-truth affected states of a change of this kind, cached
        per layout and kind.

        States whose optimal action differs before and after the change
        (:func:`dynrl_cli.world.groundtruth.affected_states`): the wall at its initial and
        final length for extend, abrupt and retract; the goal area and ``goal_after`` for
        goal; none for none (and for goal in a layout without ``goal_after``).
        """
        key = f"{layout_path or ''}|{kind}"
        if key not in self._affected:
            lay, r, step = self.layout_of(layout_path), self.radius, self.step_mm
            if kind == "none" or (kind == "goal" and lay.goal_after is None):
                m = np.zeros(lay.n_states, dtype=bool)
            else:
                m = self.facts.answer(
                    "affected", {"layout": self.facts.layout(lay), "kind": kind, "radius_mm": worldfacts.num(r),
                                 "step_mm": worldfacts.num(step)},
                    lambda: _affected_states(lay, kind, r, step), worldfacts.encode_mask, worldfacts.decode_mask)
            self._affected[key] = m
        return self._affected[key]

    def curves(self, keys: Sequence[str], episodes: int, columns: Sequence[str] = CURVES
               ) -> dict[str, np.ndarray]:
        """The per-episode ``columns`` of runs ``keys`` as (R, ``episodes``) arrays."""
        from dynrl_cli.analysis.results import read_curves

        return read_curves([self.run_file[k] for k in keys], keys, columns, episodes, CURVE_DTYPES)

    def snapshot_path(self, run_key: str) -> Path:
        """Where the run's snapshot file is (it may not exist)."""
        from dynrl_cli.experiment import store

        return store.snapshot_path(self.run_folder.get(run_key, self.path), run_key)

    _snap_path = snapshot_path

    def snapshot(self, run_key: str) -> dict[str, np.ndarray] | None:
        p = self._snap_path(run_key)
        if not p.is_file():
            return None
        with np.load(p) as z:
            if not {"episodes", "q", "detections"} <= set(z.files):
                return None
            return {k: np.asarray(z[k]) for k in ("episodes", "q", "detections")}

    def events(self, run_key: str) -> tuple[np.ndarray, int] | None:
        """The run's detection log: (events (n, 2) as (episode, state), events dropped
        beyond the log's capacity); None when its snapshot file has no log (older runs)."""
        p = self._snap_path(run_key)
        if not p.is_file():
            return None
        with np.load(p) as z:
            if "events" not in z.files:
                return None
            ev = np.asarray(z["events"], dtype=np.int64).reshape(-1, 2)
            dropped = int(np.asarray(z["events_dropped"])) if "events_dropped" in z.files else 0
        return ev, dropped


def _affected_states(lay: Layout, kind: str, r: float, step: float) -> np.ndarray:
    """The world's one ground truth by change kind (a writable copy of its cached mask)."""
    from dynrl_cli.world.groundtruth import affected_by_change

    return np.array(affected_by_change(lay, kind, r, step))


def _find_world(config: dict[str, Any]) -> dict[str, Any] | None:
    for node in (config.get("config"), config.get("base"), config):
        if isinstance(node, dict) and isinstance(node.get("world"), dict):
            return dict(node["world"])
    return None


def _layout_for(out: Path, world: dict[str, Any] | None, notes: list[str]) -> tuple[Layout, Path]:
    from dynrl_cli.world.layout import LayoutError, load_layout

    if world is None or not world.get("layout"):
        notes.append(f"no layout named in {out / 'config.yaml'}: using the packaged paper room")
        return load_layout(DEFAULT_LAYOUT), DEFAULT_LAYOUT
    lp = Path(str(world["layout"]))
    for cand in (lp, out / lp, out / lp.name):
        if cand.is_file():
            try:
                return load_layout(cand), cand
            except LayoutError as exc:
                raise ResultsError(str(exc)) from None
    raise ResultsError(f"layout file {lp} named in {out / 'config.yaml'} not found "
                       "(copy it next to the results)")


def load_results(out: str | Path, controls: Sequence[str | Path] = ()) -> Results:
    """Open ``out`` (its ``config.yaml``, the footers of ``out/runs/*.parquet``, the layout),
    and with it the folders ``controls`` (e.g. a no-change sweep): their runs join the
    table, configured by their own ``config.yaml``.

    Raises:
        ResultsError: missing or empty folder, unreadable files, missing columns.
    """
    d = Path(out)
    parts = []
    notes: list[str] = []
    config: dict[str, Any] = {}
    layout: Layout | None = None
    lp = DEFAULT_LAYOUT
    world: dict[str, Any] | None = None
    for i, folder in enumerate([d, *(Path(c) for c in controls)]):
        idx, cfg = _open_folder(folder, notes)
        if i == 0:
            config, world = cfg, _find_world(cfg)
            layout, lp = _layout_for(folder, world, notes)
        parts.append((folder, idx, cfg))
    assert layout is not None
    index = sorted((r for p in parts for r in p[1]), key=lambda r: str(r["run_key"]))
    keys = [str(r["run_key"]) for r in index]
    if len(set(keys)) != len(keys):
        raise ResultsError(f"the same run key is in more than one of {', '.join(str(p[0]) for p in parts)}")
    names = list(dict.fromkeys(c for r in index for c in r if c not in ("file", "episodes", "folder")))
    cols = {c: _column([r.get(c) for r in index]) for c in names}
    base = set(REQUIRED) | ALIASES
    extras = sorted(c for c in cols if c not in base)
    folder_of = np.array([r["folder"] for r in index], dtype=object)
    run_det: dict[str, str] = {}
    run_hold: dict[str, int] = {}
    run_layout: dict[str, Path] = {}
    for folder, _idx, cfg in parts:
        sel = np.flatnonzero(folder_of == str(folder))
        settings = _Settings(cfg, cols)
        run_det.update({keys[j]: settings.detector(int(j)) for j in sel})
        run_hold.update({keys[j]: settings.hold(int(j)) for j in sel})
        named = (_find_world(cfg) or {}).get("layout") if folder == d else (world or {}).get("layout")
        run_layout.update(_run_layouts(folder, lp, settings, cols["run_key"], sel, named, notes))
    first = np.arange(len(keys))
    extras = _drop_redundant(extras, cols, first, run_det, cols["run_key"])
    return Results(d, cols, config, layout, lp, world or {}, extras, notes, run_det, run_hold, run_layout,
                   first.astype(np.int32), keys, {k: r["file"] for k, r in zip(keys, index, strict=True)},
                   {k: int(r["episodes"]) for k, r in zip(keys, index, strict=True)},
                   {k: Path(r["folder"]) for k, r in zip(keys, index, strict=True)},
                   [Path(c) for c in controls], worldfacts.read([d, *(Path(c) for c in controls)]))


def _column(values: list[Any]) -> np.ndarray:
    """An index column as a numpy array: numbers as numbers, anything else (or a column
    some runs lack) as objects, None for missing."""
    vals = [None if (isinstance(v, float) and math.isnan(v)) else v for v in values]
    if all(isinstance(v, bool | np.bool_) for v in vals):
        return np.array(vals, dtype=bool)
    if all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in vals):
        return np.array(vals, dtype=np.int64)
    if all(v is None or isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
           for v in vals):  # numbers with gaps: NaN where a run lacks the column, as Arrow gives
        return np.array([math.nan if v is None else v for v in vals], dtype=np.float64)
    return np.array(vals, dtype=object)


def _open_folder(d: Path, notes: list[str]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The run index and config of one folder, checked."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import yaml

    from dynrl_cli.analysis.results import index_rows, run_files
    from dynrl_cli.experiment import store

    if not d.exists():
        raise ResultsError(f"results folder not found: {d}")
    if not d.is_dir():
        raise ResultsError(f"{d} is not a folder")
    try:
        idx = index_rows([d])
        names = {c for r in idx for c in r} | set(pq.read_schema(run_files(d)[0]).names)
    except FileNotFoundError:
        raise ResultsError(f"no results in {d} (expected {d / 'runs'}/*.parquet from dynrl run)") from None
    except (pa.ArrowException, OSError) as exc:
        raise ResultsError(f"cannot read the results in {d}: {_damaged_file(d, exc)}") from None
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise ResultsError(f"results in {d} lack column(s) {', '.join(missing)}; "
                           "were they written by dynrl run?")
    idx = [r for r in idx if r["episodes"] > 0]
    if not idx:
        raise ResultsError(f"no results in {d} (the run files hold no episodes)")
    try:
        config = store.read_config(d) or {}
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
        config = {}  # a broken config.yaml only costs us the layout, which has a default
        notes.append(f"{d / 'config.yaml'} unreadable ({type(exc).__name__})")
    return idx, config


def _run_layouts(d: Path, base: Path, settings: _Settings, keys: np.ndarray, first: np.ndarray,
                 named: Any, notes: list[str]) -> dict[str, Path]:
    """Layout files of the runs that name another ``world.layout`` than the results (a
    swept or variant value). A relative name is looked for as given, in the results folder
    and next to the results' layout (and its parent folder); runs whose file is not found
    keep the results' layout, with a note."""
    out: dict[str, Path] = {}
    found: dict[str, Path | None] = {}
    for j in first:
        v = settings.get("world.layout", int(j), None)
        if not _present(v) or str(v) == str(named):
            continue
        name = str(v)
        if name not in found:
            lp = Path(name)
            cands = [lp] if lp.is_absolute() else [
                d / lp, d / lp.name, base.parent / lp.name, base.parent.parent / lp, Path.cwd() / lp]
            hit = next((c for c in cands if c.is_file()), None)
            found[name] = hit.resolve() if hit is not None else None
            if hit is None:
                notes.append(f"layout {name} of some runs not found (copy it next to the results): "
                             f"their ground truth and optimal paths use {base.name}")
        hit = found[name]
        if hit is not None and hit != base.resolve():
            out[str(keys[j])] = hit
    return out


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _present(v: Any) -> bool:
    return v is not None and not (isinstance(v, float) and math.isnan(v))


class _Settings:
    """A run's config values where the table has no column for them: a swept column of
    that name, else the run's sweep variant, else the saved (base) config."""

    def __init__(self, config: dict[str, Any], cols: dict[str, np.ndarray]) -> None:
        node = next((n for n in (config.get("config"), config.get("base")) if isinstance(n, dict)), config)
        self.base = _flatten(node)
        sweep = config.get("sweep")
        contents = sweep.get("contents") if isinstance(sweep, dict) else None
        variants = contents.get("variants") if isinstance(contents, dict) else None
        self.variants = {str(k): _flatten(v) for k, v in (variants or {}).items() if isinstance(v, dict)}
        self.cols = cols

    def get(self, key: str, j: int, default: Any) -> Any:
        c = self.cols
        if key in c and _present(c[key][j]):
            return c[key][j]
        if "variant" in c and _present(c["variant"][j]):
            v = self.variants.get(str(c["variant"][j]), {})
            if key in v:
                return v[key]
        return self.base.get(key, default)

    def detector(self, j: int) -> str:
        c = self.cols
        if str(c["method"][j]) == "QL":
            return "none"
        if "detector" in c and _present(c["detector"][j]) and str(c["detector"][j]):
            return str(c["detector"][j])
        return str(self.get("detector.kind", j, "macd"))

    def hold(self, j: int) -> int:
        try:
            return int(self.get("change.hold_episodes", j, 500))
        except (TypeError, ValueError):
            return 500


def _drop_redundant(extras: list[str], cols: dict[str, np.ndarray], first: np.ndarray,
                    run_det: dict[str, str], keys: np.ndarray) -> list[str]:
    """Leave out of ``extras`` the columns of :data:`MAYBE_REDUNDANT` that never split a
    group of runs otherwise alike (a ``variant`` naming the detector, say)."""
    out = list(extras)
    for cand in MAYBE_REDUNDANT:
        if cand not in out:
            continue
        others = [e for e in out if e != cand]
        seen: dict[tuple[Any, ...], str] = {}
        redundant = True
        for j in first:
            k = (str(cols["method"][j]), run_det[str(keys[j])], str(cols["change_kind"][j]),
                 int(cols["change_start"][j]), int(cols["change_duration"][j]),
                 *(_fmt(cols[e][j]) for e in others))
            v = _fmt(cols[cand][j])
            if seen.setdefault(k, v) != v:
                redundant = False
                break
        if redundant:
            out = others
    return out


def _damaged_file(d: Path, exc: BaseException) -> str:
    """The first run file of ``d`` whose footer does not read back, named with the fix
    (else what the reader said)."""
    import pyarrow.parquet as pq

    from dynrl_cli.analysis.results import run_files

    for f in run_files(d):
        try:
            pq.read_metadata(f)
        except Exception as e:  # pyarrow raises several kinds for a damaged file
            first = str(e).splitlines()[0][:80] if str(e) else type(e).__name__
            return f"{f} is damaged ({first}); delete it and run the same command again to recompute it"
    return str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__

"""``dynrl plot`` without the CLI: load a results directory, group its runs into
conditions, compute the summary of adaptation metrics and the classification. The
figures are built from these in :func:`dynrl_cli.analysis.figures.build_figures`.

Everything a user can get wrong (missing folder, no runs, foreign columns) raises
:class:`ResultsError` with a one-line message for the CLI.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from dynrl_cli.analysis import metrics as M
from dynrl_cli.analysis.classify import Classification, ClassifyParams, classify
from dynrl_cli.world.layout import Layout

#: Columns ``dynrl run`` writes (see ``experiment/store.py``).
REQUIRED = ("run_key", "method", "change_kind", "change_start", "change_duration", "seed",
            "episode", "steps", "detections", "truncated", "wall_end_x", "entropy")
#: Swept keys that repeat a base column; they do not split groups.
ALIASES = {"agent.method", "change.kind", "change.start_episode", "change.duration_episodes",
           "seeds", "seed", "config_hash", "detector"}
#: Columns that split groups only where they are not already given by the rest of a run's
#: group key (e.g. a sweep's ``variant`` that just names the detector).
MAYBE_REDUNDANT = ("variant", "detector.kind")
#: Detectors in the order of tables and figures; ``none`` is QL.
DETECTORS = ("none", "macd", "page_hinkley", "adwin", "oracle", "periodic")
#: The paper's two methods as (method, detector).
PAPER_PAIRS = {("QL", "none"), ("PD", "macd")}
#: Change kinds in the order of tables and figures.
KINDS = ("extend", "abrupt", "retract", "goal", "none")
DEFAULT_LAYOUT = Path(__file__).resolve().parents[1] / "layouts" / "paper.yaml"


class ResultsError(ValueError):
    """A results directory that cannot be analysed; the message is for the user."""


@dataclass(frozen=True)
class MetricParams:
    """Parameters of the summary metrics and figures (docs/metrics.md)."""

    smooth: int = 25
    """Moving-average window (episodes) of curves and of the curve-based metrics."""
    pre_window: int = 100
    """Episodes before the change that give the pre-change level."""
    tail: int = 100
    """Last episodes of a run that give the final level."""
    tol: float = 0.10
    """Recovery: the smoothed steps stay within (1 + tol) * reference."""
    window_post: int = 200
    """Episodes after the change (after t_EE for extend) that still belong to its window."""
    n_boot: int = 2000
    """Bootstrap resamples for the summary intervals."""
    band_boot: int = 1000
    """Bootstrap resamples for the bands of the figures."""
    level: float = 0.95
    """Confidence level of intervals and bands."""
    seed: int = 0
    """Seed of the bootstrap generator."""
    greedy_steps: int = 400
    """Step limit of a greedy trajectory in fig1."""

    def __post_init__(self) -> None:
        if self.smooth < 1 or self.pre_window < 1 or self.tail < 1 or self.greedy_steps < 1:
            raise ValueError("smooth, pre_window, tail and greedy_steps must be >= 1")
        if self.tol < 0 or self.window_post < 0:
            raise ValueError("tol and window_post must be >= 0")
        if self.n_boot < 1 or self.band_boot < 1 or not 0 < self.level < 1:
            raise ValueError("n_boot and band_boot must be >= 1, level in (0, 1)")


def parse_params(items: Sequence[str], metric: MetricParams, cls: ClassifyParams
                 ) -> tuple[MetricParams, ClassifyParams]:
    """Apply ``metric.NAME=VALUE`` / ``classify.NAME=VALUE`` overrides.

    Raises:
        ResultsError: unknown name or a value of the wrong type or range.
    """
    upd: dict[str, dict[str, Any]] = {"metric": {}, "classify": {}}
    targets: dict[str, Any] = {"metric": metric, "classify": cls}
    for item in items:
        key, sep, raw = item.partition("=")
        prefix, _, name = key.strip().partition(".")
        if not sep or prefix not in upd:
            raise ResultsError(f"--param {item!r}: expected metric.NAME=VALUE or classify.NAME=VALUE")
        types = {f.name: type(getattr(targets[prefix], f.name)) for f in fields(targets[prefix])}
        if name not in types:
            raise ResultsError(f"--param {key}: unknown; known: "
                               + ", ".join(f"{prefix}.{n}" for n in types))
        try:
            upd[prefix][name] = types[name](raw.strip())
        except ValueError:
            raise ResultsError(f"--param {key}: {raw!r} is not a {types[name].__name__}") from None
    try:
        return replace(metric, **upd["metric"]), replace(cls, **upd["classify"])
    except ValueError as exc:
        raise ResultsError(f"--param: {exc}") from None


# --- loading ---------------------------------------------------------------------------

@dataclass
class Results:
    """A results directory read into memory."""

    path: Path
    columns: dict[str, np.ndarray]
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
            from dynrl_cli.world.geometry import shortest_path_length

            lay, r = self.layout_of(layout_path), self.radius
            ga = lay.goal_after
            self._paths[key] = (
                shortest_path_length(lay, 0.0, r), shortest_path_length(lay, 1.0, r),
                math.nan if ga is None else shortest_path_length(lay.model_copy(update={"goal": ga}), 0.0, r))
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
            from dynrl_cli.world.groundtruth import affected_states

            lay, r, step = self.layout_of(layout_path), self.radius, self.step_mm
            if kind == "none" or (kind == "goal" and lay.goal_after is None):
                m = np.zeros(lay.n_states, dtype=bool)
            elif kind == "goal":
                m = affected_states(lay, r, step, 0.0, 0.0, lay.goal_after)
            else:
                m = affected_states(lay, r, step, 0.0, 1.0)
            self._affected[key] = m
        return self._affected[key]

    def snapshot(self, run_key: str) -> dict[str, np.ndarray] | None:
        p = self.path / "snapshots" / f"{run_key}.npz"
        if not p.is_file():
            return None
        with np.load(p) as z:
            if not {"episodes", "q", "detections"} <= set(z.files):
                return None
            return {k: np.asarray(z[k]) for k in ("episodes", "q", "detections")}

    def events(self, run_key: str) -> tuple[np.ndarray, int] | None:
        """The run's detection log: (events (n, 2) as (episode, state), events dropped
        beyond the log's capacity); None when its snapshot file has no log (older runs)."""
        p = self.path / "snapshots" / f"{run_key}.npz"
        if not p.is_file():
            return None
        with np.load(p) as z:
            if "events" not in z.files:
                return None
            ev = np.asarray(z["events"], dtype=np.int64).reshape(-1, 2)
            dropped = int(np.asarray(z["events_dropped"])) if "events_dropped" in z.files else 0
        return ev, dropped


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


def load_results(out: str | Path) -> Results:
    """Read ``out/config.yaml``, every ``out/runs/*.parquet`` and the layout.

    Raises:
        ResultsError: missing or empty folder, unreadable files, missing columns.
    """
    import pyarrow as pa
    import yaml

    from dynrl_cli.experiment import store

    d = Path(out)
    if not d.exists():
        raise ResultsError(f"results folder not found: {d}")
    if not d.is_dir():
        raise ResultsError(f"{d} is not a folder")
    try:
        table = store.read_results(d)
    except FileNotFoundError:
        raise ResultsError(f"no results in {d} (expected {d / 'runs'}/*.parquet from dynrl run)") from None
    except (pa.ArrowException, OSError) as exc:
        raise ResultsError(f"cannot read the results in {d}: {exc}") from None
    missing = [c for c in REQUIRED if c not in table.column_names]
    if missing:
        raise ResultsError(f"results in {d} lack column(s) {', '.join(missing)}; "
                           "were they written by dynrl run?")
    if table.num_rows == 0:
        raise ResultsError(f"no results in {d} (the run files hold no episodes)")
    cols: dict[str, np.ndarray] = {}
    codes: np.ndarray | None = None
    names: list[str] = []
    for n in table.column_names:
        col = table.column(n)
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            cols[n], c, u = _strings(col)
            if n == "run_key":
                codes, names = c, u
        else:
            cols[n] = col.to_numpy(zero_copy_only=False)
    del table
    notes: list[str] = []
    try:
        config = store.read_config(d) or {}
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
        config = {}  # a broken config.yaml only costs us the layout, which has a default
        notes.append(f"{d / 'config.yaml'} unreadable ({type(exc).__name__})")
    world = _find_world(config)
    layout, lp = _layout_for(d, world, notes)
    base = set(REQUIRED) | ALIASES
    extras = sorted(c for c in cols if c not in base)
    settings = _Settings(config, cols)
    keys = cols["run_key"]
    assert codes is not None
    # the first row of every run (the table is sorted by run; a run split in blocks repeats)
    first = np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])
    run_det = {str(keys[j]): settings.detector(int(j)) for j in first}
    run_hold = {str(keys[j]): settings.hold(int(j)) for j in first}
    run_layout = _run_layouts(d, lp, settings, keys, first, (world or {}).get("layout"), notes)
    extras = _drop_redundant(extras, cols, first, run_det, keys)
    return Results(d, cols, config, layout, lp, world or {}, extras, notes, run_det, run_hold,
                   run_layout, codes, names)


def _strings(col: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """A string column as an object array in which equal values are one shared Python
    string (8 bytes a row instead of a string object per row: this is what keeps a sweep
    of millions of rows in memory), the per-row index of each value among the sorted
    distinct values, and those values. Nulls become None (index -1)."""
    enc = col.combine_chunks().dictionary_encode()
    values = enc.dictionary.to_pylist()
    order = sorted(range(len(values)), key=values.__getitem__)
    rank = np.empty(len(values) + 1, dtype=np.int32)
    rank[order] = np.arange(len(values), dtype=np.int32)
    rank[-1] = -1
    idx = enc.indices.fill_null(-1).to_numpy(zero_copy_only=False).astype(np.intp)
    shared = np.array([*values, None], dtype=object)
    return shared[idx], rank[idx], [values[i] for i in order]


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


# --- groups ----------------------------------------------------------------------------

@dataclass
class Group:
    """The runs of one condition: (method, change kind, start, duration, swept values)."""

    method: str
    kind: str
    start: int
    duration: int
    extras: tuple[tuple[str, str], ...]
    seeds: np.ndarray
    run_keys: list[str]
    steps: np.ndarray
    """(R, T) steps per episode."""
    detections: np.ndarray
    """(R, T) detections per episode."""
    truncated: np.ndarray
    """(R, T) bool."""
    entropy: np.ndarray
    """(R, T) mean normalised policy entropy over the visited states."""
    detector: str = "macd"
    """The detector (``"none"`` for QL)."""
    hold: int = 500
    """``change.hold_episodes`` (retract)."""
    layout_path: Path | None = None
    """The runs' layout file when it is not the results' one (:attr:`Results.run_layout`)."""

    @property
    def end(self) -> int:
        """t_EE, the episode the change is complete: t_ES for the one-episode changes
        (abrupt, goal), else t_ES + duration (for retract: the end of the extension)."""
        return self.start if self.kind in ("abrupt", "goal") else self.start + self.duration

    @property
    def changes(self) -> bool:
        return self.kind != "none"

    @property
    def episodes(self) -> int:
        return int(self.steps.shape[1])

    @property
    def condition(self) -> tuple[tuple[str, str], ...]:
        """What splits figures: the duration and the swept values."""
        return (("change_duration", str(self.duration)),) + self.extras

    @property
    def paper(self) -> bool:
        """Whether this is one of the paper's methods (QL, or PD with its MACD detector)."""
        return (self.method, self.detector) in PAPER_PAIRS

    def change_label(self) -> str:
        if not self.changes:
            return "no change"
        return f"change at {self.start}" if self.kind == "extend" else f"{self.kind} change at {self.start}"

    def sort_key(self) -> tuple[Any, ...]:
        return (self.method, _order(DETECTORS, self.detector), self.extras, self.duration,
                not self.changes, _order(KINDS, self.kind), self.start)


def _order(names: Sequence[str], name: str) -> tuple[int, str]:
    return (names.index(name) if name in names else len(names), name)


def detector_order(name: str) -> tuple[int, str]:
    """Sort key of a detector name: the order of :data:`DETECTORS`, unknown names last."""
    return _order(DETECTORS, name)


def kind_order(name: str) -> tuple[int, str]:
    """Sort key of a change kind: the order of :data:`KINDS`, unknown kinds last."""
    return _order(KINDS, name)


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def build_groups(res: Results, notes: list[str] | None = None) -> list[Group]:
    """Group the runs; each group's arrays are cut to its shortest run."""
    c = res.columns
    if res.run_codes is not None:
        codes, uk = res.run_codes, res.run_names
    else:  # columns built by hand
        uk_arr, codes = np.unique(c["run_key"].astype(str), return_inverse=True)
        uk = [str(k) for k in uk_arr]
    runs: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}
    order = np.argsort(codes, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(codes, minlength=len(uk)))]
    for i, _k in enumerate(uk):
        idx = order[bounds[i]:bounds[i + 1]]
        idx = idx[np.argsort(c["episode"][idx], kind="stable")]
        j = idx[0]
        det = res.run_detector.get(str(_k)) or ("none" if str(c["method"][j]) == "QL" else "macd")
        gk = (str(c["method"][j]), str(c["change_kind"][j]), int(c["change_start"][j]),
              int(c["change_duration"][j]), tuple((e, _fmt(c[e][j])) for e in res.extras), det)
        runs.setdefault(gk, {})[str(_k)] = idx
    groups = []
    for gk, members in runs.items():
        rk = sorted(members, key=lambda k: int(c["seed"][members[k][0]]))
        t = min(len(members[k]) for k in rk)
        if notes is not None and any(len(members[k]) != t for k in rk):
            notes.append(f"{gk[0]} {gk[5]} {gk[1]} start {gk[2]}: runs differ in length; "
                         f"cut to {t} episodes")

        def arr(name: str, dtype: Any, rk: list[str] = rk, t: int = t,
                members: dict[str, np.ndarray] = members) -> np.ndarray:
            return np.stack([np.asarray(c[name][members[k][:t]], dtype=dtype) for k in rk])

        groups.append(Group(gk[0], gk[1], gk[2], gk[3], gk[4],
                            np.array([int(c["seed"][members[k][0]]) for k in rk]), rk,
                            arr("steps", np.float64), arr("detections", np.float64),
                            arr("truncated", bool), arr("entropy", np.float64), gk[5],
                            res.run_hold.get(rk[0], 500), res.run_layout.get(rk[0])))
    return sorted(groups, key=Group.sort_key)


def varying_conditions(groups: Sequence[Group]) -> list[str]:
    """Names of the condition entries (duration, swept keys) that differ between groups."""
    names = [n for n, _ in groups[0].condition] if groups else []
    return [n for i, n in enumerate(names) if len({g.condition[i][1] for g in groups}) > 1]


def condition_text(g: Group, varying: Sequence[str]) -> str:
    return ", ".join(f"{n}={v}" for n, v in g.condition if n in varying)


# --- summary ---------------------------------------------------------------------------

def change_window(g: Group, p: MetricParams) -> tuple[int, int]:
    """Episodes [lo, hi) whose detections count as detections of ``g``'s change
    (:func:`dynrl_cli.analysis.metrics.change_window`), cut to the runs' length."""
    lo, hi = M.change_window(g.kind, g.start, g.duration, g.hold, p.window_post)
    return lo, min(hi, g.episodes)


@dataclass(frozen=True)
class RunScores:
    """Per-run detection scores of one group against the ground truth, shape (R,) each."""

    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray
    delay: np.ndarray
    source: str
    """Where the delay came from: ``events``, ``snapshots`` (fallback), ``mixed`` or ``""``."""
    incomplete: int
    """Runs whose detection log overflowed inside the change window."""
    missing: int
    """Runs with neither a detection log nor snapshots."""


def detection_scores(res: Results, g: Group, p: MetricParams) -> RunScores:
    """Precision, recall, F1 and delay of every run of ``g`` (docs/metrics.md).

    From each run's detection log (snapshot array ``events``); a run whose snapshot file
    predates the log gets only the delay, approximated from its snapshots
    (:func:`dynrl_cli.analysis.metrics.detection_delay`). All NaN for a group without a
    change inside its runs.
    """
    n = len(g.run_keys)
    out = {k: np.full(n, np.nan) for k in ("precision", "recall", "f1", "delay")}
    if not g.changes or g.start >= g.episodes:
        return RunScores(out["precision"], out["recall"], out["f1"], out["delay"], "", 0, 0)
    aff = res.affected(g.kind, g.layout_path)
    window = change_window(g, p)
    sources: set[str] = set()
    incomplete = missing = 0
    for r, key in enumerate(g.run_keys):
        log = res.events(key)
        if log is not None:
            ev, dropped = log
            until = int(ev[-1, 0]) if dropped > 0 and len(ev) else None
            incomplete += int(until is not None and until < window[1])
            sc = M.score_detections(ev, aff, window, until)
            out["precision"][r], out["recall"][r], out["f1"][r] = sc.precision, sc.recall, sc.f1
            out["delay"][r] = sc.delay
            sources.add("events")
            continue
        snap = res.snapshot(key)
        if snap is None:
            missing += 1
            continue
        out["delay"][r] = M.detection_delay(snap["episodes"], snap["detections"], aff,
                                            g.detections[r], g.start)
        sources.add("snapshots")
    source = "mixed" if len(sources) > 1 else next(iter(sources), "")
    return RunScores(out["precision"], out["recall"], out["f1"], out["delay"], source, incomplete, missing)


#: Summary metrics that carry a bootstrap interval (columns NAME, NAME_lo, NAME_hi).
INTERVAL_COLUMNS = ("steps_before", "peak", "recovery", "area", "false_detections",
                    "false_alarm_rate", "detection_delay", "precision", "recall", "f1", "truncated")


def _scale(res: Results, g: Group) -> float:
    """rho: the pre-change level carried over to the room the run ends in."""
    if not g.changes:
        return 1.0
    if g.kind == "retract" and g.start + 2 * g.duration + g.hold < g.episodes:
        return 1.0  # the wall is back at its initial length by the end of the run
    before_l, after_l = res.optimal_lengths(g.kind, g.layout_path)
    return after_l / before_l if before_l > 0 and math.isfinite(after_l) else 1.0


def summary_row(res: Results, g: Group, p: MetricParams, varying: Sequence[str],
                notes: list[str] | None = None) -> dict[str, Any]:
    """One summary row: every metric of docs/metrics.md for one group."""
    w, s, e = p.smooth, g.start, g.end
    boot: dict[str, Any] = {"n_resamples": p.n_boot, "level": p.level, "seed": p.seed}
    scale = _scale(res, g)

    def pre(c: np.ndarray) -> np.ndarray:
        return M.pre_change_level(c, s, p.pre_window)

    def peak(c: np.ndarray) -> np.ndarray:
        return M.peak_after(M.smooth(c, w), s)

    def recovery(c: np.ndarray) -> np.ndarray:
        sm = M.smooth(c, w)
        ref = M.recovery_reference(pre(c), M.final_level(sm, p.tail), scale)
        return M.recovery_episodes(sm, e, ref, p.tol)

    def area(c: np.ndarray) -> np.ndarray:
        sm = M.smooth(c, w)
        return M.excess_area(sm, s, M.final_level(sm, p.tail))

    nan = M.Interval(math.nan, math.nan, math.nan)
    changed = g.changes and s < g.episodes
    # without a change every detection is a false one
    quiet = s if changed else g.episodes
    stats = {
        "steps_before": M.bootstrap_curve_stat(g.steps, pre, **boot),
        "peak": M.bootstrap_curve_stat(g.steps, peak, **boot) if changed else nan,
        "recovery": M.bootstrap_curve_stat(g.steps, recovery, **boot) if changed else nan,
        "area": M.bootstrap_curve_stat(g.steps, area, **boot) if changed else nan,
        "false_detections": M.bootstrap_mean(M.false_detections(g.detections, quiet), **boot),
        "false_alarm_rate": M.bootstrap_mean(M.false_alarm_rate(g.detections, quiet), **boot),
    }
    sc = detection_scores(res, g, p)
    stats["detection_delay"] = M.bootstrap_mean(sc.delay, **boot)
    stats["precision"] = M.bootstrap_mean(sc.precision, **boot)
    stats["recall"] = M.bootstrap_mean(sc.recall, **boot)
    stats["f1"] = M.bootstrap_mean(sc.f1, **boot)
    stats["truncated"] = M.bootstrap_mean(M.truncated_episodes(g.truncated), **boot)
    what = f"{g.method} {g.detector} {g.change_label()}"
    if notes is not None and sc.source in ("snapshots", "mixed"):
        notes.append(f"{what}: some runs have no detection log in their snapshots (written before "
                     "it existed): their delay is the snapshot approximation, without precision/recall")
    if notes is not None and sc.incomplete:
        notes.append(f"{what}: the detection log of {sc.incomplete} run(s) overflowed inside the "
                     "change window: their precision, recall and F1 are left out")
    if notes is not None and sc.missing:
        notes.append(f"{what}: {sc.missing} run(s) have no snapshot file: no detection scores")

    row: dict[str, Any] = {"method": g.method, "detector": g.detector, "change_kind": g.kind,
                           "change_start": s, "change_duration": g.duration}
    row.update({n: v for n, v in g.condition if n in varying and n != "change_duration"})
    row.update({"runs": len(g.run_keys), "episodes": g.episodes, "smooth": w})
    for name in INTERVAL_COLUMNS:
        iv = stats[name]
        row[name], row[f"{name}_lo"], row[f"{name}_hi"] = iv.estimate, iv.lo, iv.hi
    mean_sm = M.smooth(g.steps.mean(0), w)
    row["peak_episode"] = float(M.peak_episode(mean_sm, s)) if changed else math.nan
    row["final_level"] = float(M.final_level(mean_sm, p.tail))
    row["recovery_reference"] = float(M.recovery_reference(
        pre(g.steps.mean(0)), row["final_level"], scale)) if changed else math.nan
    row["detected_runs"] = int(np.isfinite(sc.delay).sum())
    row["truncated_total"] = int(g.truncated.sum())
    row["window_end"] = change_window(g, p)[1] if changed else math.nan
    row["affected_states"] = int(res.affected(g.kind, g.layout_path).sum()) if changed else 0
    row["delay_source"] = sc.source
    return row


def summarize(res: Results, groups: Sequence[Group], p: MetricParams,
              notes: list[str] | None = None) -> list[dict[str, Any]]:
    """One row per group (method x detector x change kind x start x swept values)."""
    varying = varying_conditions(groups)
    mine: list[str] = []
    rows = [summary_row(res, g, p, varying, mine) for g in groups]
    if notes is not None:  # one note per kind of problem, naming the groups
        by_text: dict[str, list[str]] = {}
        for n in mine:
            what, _, text = n.partition(": ")
            by_text.setdefault(text, []).append(what)
        for text, whats in by_text.items():
            shown = ", ".join(whats[:3]) + (f" and {len(whats) - 3} more" if len(whats) > 3 else "")
            notes.append(f"{shown}: {text}")
    return rows


#: The ranking's criteria: (summary column, higher is better).
RANKED = (("recovery", False), ("area", False), ("f1", True))


def ranking_rows(rows: Sequence[dict[str, Any]], varying: Sequence[str]) -> list[dict[str, Any]]:
    """Per change (kind, start, duration and swept values) the detectors ranked by the
    point estimates of recovery, area (lower is better) and F1 (higher is better).

    Ranks are competition ranks (1 = best, ties share a rank); a criterion that is
    undefined for a group (NaN) leaves its rank empty. Within a change, rows are in the
    order of their recovery rank, then area rank, then F1 rank. No-change groups are left out.
    """
    conds = [v for v in varying if v != "change_duration"]
    blocks: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        if r["change_kind"] == "none":
            continue
        key = (r["change_kind"], r["change_start"], r["change_duration"], *(r.get(c) for c in conds))
        blocks.setdefault(key, []).append(r)

    def block_order(k: tuple[Any, ...]) -> tuple[Any, ...]:
        return (_order(KINDS, k[0]), k[1], k[2], tuple(str(x) for x in k[3:]))

    out: list[dict[str, Any]] = []
    for key in sorted(blocks, key=block_order):
        rs = blocks[key]
        ranks = {m: M.rank([float(r[m]) for r in rs], hi) for m, hi in RANKED}
        block = []
        for i, r in enumerate(rs):
            row: dict[str, Any] = {"change_kind": key[0], "change_start": key[1], "change_duration": key[2]}
            row.update({c: r.get(c) for c in conds})
            row.update({"detector": r["detector"], "method": r["method"], "runs": r["runs"]})
            for m, _hi in RANKED:
                row[m], row[f"{m}_rank"] = r[m], float(ranks[m][i])
            for m in ("precision", "recall", "detection_delay", "false_alarm_rate"):
                row[m] = r[m]
            row["detected_runs"] = r["detected_runs"]
            block.append(row)

        def row_order(x: dict[str, Any]) -> tuple[Any, ...]:
            rk = tuple(math.inf if math.isnan(x[f"{m}_rank"]) else x[f"{m}_rank"] for m, _ in RANKED)
            return (*rk, _order(DETECTORS, x["detector"]))

        out += sorted(block, key=row_order)
    return out


def _align(table: list[list[str]], n_left: int) -> str:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(x.rjust(wd) if j >= n_left else x.ljust(wd)
                               for j, (x, wd) in enumerate(zip(row, widths, strict=True)))
                     for row in table)


def format_ranking(rows: Sequence[dict[str, Any]]) -> str:
    """Ranking rows as aligned text: ``estimate (#rank)`` per criterion."""
    if not rows:
        return "(no changes to rank)"
    ids = [k for k in rows[0] if k not in {"method", "runs", "detected_runs", "precision", "recall",
                                           "detection_delay", "false_alarm_rate"}
           and k not in {m for m, _ in RANKED} and not k.endswith("_rank")]
    if len({r["change_duration"] for r in rows}) == 1:
        ids.remove("change_duration")
    head = {"change_kind": "kind", "change_start": "start", "change_duration": "duration",
            "recovery": "recovery (episodes)", "area": "area (steps x ep.)", "f1": "F1"}

    def cell(r: dict[str, Any], m: str) -> str:
        rk = r[f"{m}_rank"]
        return f"{_num(r[m])} (#{rk:.0f})" if not math.isnan(rk) else "-"

    table = [[head.get(k, k) for k in ids] + [head[m] for m, _ in RANKED]]
    table += [[str(r[k]) for k in ids] + [cell(r, m) for m, _ in RANKED] for r in rows]
    return _align(table, len(ids))


def format_table(rows: Sequence[dict[str, Any]], metrics: Sequence[str]) -> str:
    """Summary rows as aligned text: the group columns, then ``estimate [lo, hi]`` per metric."""
    if not rows:
        return "(no groups)"
    skip = {"change_duration", "episodes", "smooth", "truncated_total", "peak_episode", "detected_runs",
            "final_level", "recovery_reference", "window_end", "affected_states", "delay_source"}
    ids = [k for k in rows[0] if k not in skip and k not in INTERVAL_COLUMNS
           and not k.endswith(("_lo", "_hi"))]
    keys = ids + list(metrics)

    def cell(r: dict[str, Any], k: str) -> str:
        v = r[k]
        if k in INTERVAL_COLUMNS:
            if isinstance(v, float) and math.isnan(v):
                return "-"
            return f"{_num(v)} [{_num(r[k + '_lo'])}, {_num(r[k + '_hi'])}]"
        if k == "detected_runs":
            return f"{v}/{r['runs']}"
        return _num(v) if isinstance(v, float) else str(v)

    head = {"change_kind": "kind", "change_start": "start", "steps_before": "steps before",
            "false_detections": "false detections", "false_alarm_rate": "false alarms / 1000 ep.",
            "detection_delay": "delay (episodes)", "detected_runs": "detected",
            "recovery": "recovery (episodes)", "area": "area (steps x ep.)", "f1": "F1"}
    table = [[head.get(k, k) for k in keys]] + [[cell(r, k) for k in keys] for r in rows]
    return _align(table, len(ids))


def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == math.inf:
        return "never"
    a = abs(v)
    return f"{v:.0f}" if a >= 1000 else f"{v:.1f}" if a >= 10 else f"{v:.2f}"


# --- classification --------------------------------------------------------------------

@dataclass
class Typed:
    """A group's classification with the reference it used."""

    group: Group
    result: Classification
    reference: np.ndarray
    reference_text: str


def reference_for(g: Group, groups: Sequence[Group]) -> tuple[np.ndarray, str]:
    """The no-change entropy curve (T',) of ``g``'s method and detector, and where it came from.

    No-change runs of the same method, detector and condition are preferred, then of the
    same method and detector alone; otherwise the pre-change part of their latest change
    (of the same change kind and condition first).
    """
    mine = [h for h in groups if h.method == g.method and h.detector == g.detector]
    same = [h for h in mine if not h.changes]
    for cand in ([h for h in same if h.condition == g.condition], same):
        if cand:
            return cand[0].entropy.mean(0), "no-change runs"
    latest = max((h for h in mine if h.changes),
                 key=lambda h: (h.condition == g.condition, h.kind == g.kind, h.start))
    cut = max(1, min(latest.start, latest.episodes))
    return latest.entropy.mean(0)[:cut], f"pre-change part of change at {latest.start}"


def classify_groups(groups: Sequence[Group], p: ClassifyParams) -> list[Typed]:
    out = []
    for g in groups:
        ref, text = reference_for(g, groups)
        start = g.start if g.changes else min(g.start, g.episodes)
        end = g.end if g.changes else start + g.duration
        out.append(Typed(g, classify(g.entropy.mean(0), start, end, ref, p), ref, text))
    return out


def classification_rows(typed: Sequence[Typed], varying: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    for t in typed:
        g, c = t.group, t.result
        r: dict[str, Any] = {"method": g.method, "detector": g.detector, "change_kind": g.kind,
                             "change_start": g.start, "change_duration": g.duration}
        r.update({n: v for n, v in g.condition if n in varying and n != "change_duration"})
        r.update({
            "type": c.label if g.changes else f"{c.label} (control: no change)",
            "influence": "a" if c.rise.influenced else "b",
            "process": ("1" if c.rise.impulsive else "2") if c.rise.influenced else "",
            "phase": c.phase,
            "t_ec": c.rise.t_ec, "rise": c.rise.amount, "rise_duration": c.rise.duration,
            "impulse_share": c.rise.impulse_share, "rise_threshold": c.rise.threshold,
            "slope_threshold": c.rise.slope_threshold,
            "metaphase_start": c.phases.metaphase_start, "anaphase_start": c.phases.anaphase_start,
            "phase_reference": t.reference_text,
        })
        rows.append(r)
    return rows


# --- figures ---------------------------------------------------------------------------

def greedy_trajectory(res: Results, g: Group, q: np.ndarray, episode: int, max_steps: int
                      ) -> tuple[np.ndarray, bool]:
    """Follow argmax Q (shape (S, A)) without heading noise, with the wall as in ``episode``.

    Returns:
        (xy, reached): agent-centre positions of shape (N, 2), and whether the goal was reached.
    """
    from dynrl_cli.env import DynamicPathPlanningEnv

    env = DynamicPathPlanningEnv(
        layout=res.layout_path, heading_noise_rad=0.0, change_start_episode=g.start,
        change_duration_episodes=g.duration, change_kind=g.kind, max_steps=max_steps,
        step_mm=res.step_mm, agent_radius_mm=res.radius, substeps=int(res.world.get("substeps", 2)))
    obs, info = env.reset(seed=0, options={"episode": episode})
    xy, reached = [obs], False
    for _ in range(max_steps):
        obs, _r, terminated, truncated, info = env.step(int(np.argmax(q[info["state"]])))
        xy.append(obs)
        if terminated or truncated:
            reached = terminated
            break
    env.close()
    return np.array(xy), reached

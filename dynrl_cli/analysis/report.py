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
           "seeds", "seed", "config_hash"}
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
    affected_cells: float = 2.0
    """States within this many cells of the changing wall's moving part are affected."""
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
        if self.tol < 0 or self.affected_cells < 0:
            raise ValueError("tol and affected_cells must be >= 0")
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

    @property
    def step_mm(self) -> float:
        return float(self.world.get("step_mm", 25.0))

    @property
    def radius(self) -> float:
        return float(self.world.get("agent_radius_mm", 25.0))

    @cached_property
    def optimal_mm(self) -> tuple[float, float]:
        """Shortest path lengths of the agent centre before and after the change, mm."""
        from dynrl_cli.world.geometry import shortest_path_length

        return (shortest_path_length(self.layout, 0.0, self.radius),
                shortest_path_length(self.layout, 1.0, self.radius))

    def snapshot(self, run_key: str) -> dict[str, np.ndarray] | None:
        p = self.path / "snapshots" / f"{run_key}.npz"
        if not p.is_file():
            return None
        with np.load(p) as z:
            if not {"episodes", "q", "detections"} <= set(z.files):
                return None
            return {k: np.asarray(z[k]) for k in ("episodes", "q", "detections")}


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
    cols = {n: table.column(n).to_numpy(zero_copy_only=False) for n in table.column_names}
    notes: list[str] = []
    try:
        config = store.read_config(d) or {}
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as exc:
        config = {}  # a broken config.yaml only costs us the layout, which has a default
        notes.append(f"{d / 'config.yaml'} unreadable ({type(exc).__name__})")
    world = _find_world(config)
    layout, lp = _layout_for(d, world, notes)
    base = set(REQUIRED) | ALIASES
    extras = sorted(c for c in table.column_names if c not in base)
    return Results(d, cols, config, layout, lp, world or {}, extras, notes)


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

    @property
    def end(self) -> int:
        return self.start + self.duration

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

    def change_label(self) -> str:
        return f"change at {self.start}" if self.changes else "no change"

    def sort_key(self) -> tuple[Any, ...]:
        return (self.method, self.extras, self.duration, not self.changes, self.start)


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def build_groups(res: Results, notes: list[str] | None = None) -> list[Group]:
    """Group the runs; each group's arrays are cut to its shortest run."""
    c = res.columns
    keys = c["run_key"].astype(str)
    runs: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}
    order = np.argsort(keys, kind="stable")
    uk, first = np.unique(keys[order], return_index=True)
    bounds = list(first) + [len(order)]
    for i, _k in enumerate(uk):
        idx = order[bounds[i]:bounds[i + 1]]
        idx = idx[np.argsort(c["episode"][idx], kind="stable")]
        j = idx[0]
        gk = (str(c["method"][j]), str(c["change_kind"][j]), int(c["change_start"][j]),
              int(c["change_duration"][j]), tuple((e, _fmt(c[e][j])) for e in res.extras))
        runs.setdefault(gk, {})[str(_k)] = idx
    groups = []
    for gk, members in runs.items():
        rk = sorted(members, key=lambda k: int(c["seed"][members[k][0]]))
        t = min(len(members[k]) for k in rk)
        if notes is not None and any(len(members[k]) != t for k in rk):
            notes.append(f"{gk[0]} {gk[1]} start {gk[2]}: runs differ in length; cut to {t} episodes")

        def arr(name: str, dtype: Any, rk: list[str] = rk, t: int = t,
                members: dict[str, np.ndarray] = members) -> np.ndarray:
            return np.stack([np.asarray(c[name][members[k][:t]], dtype=dtype) for k in rk])

        groups.append(Group(gk[0], gk[1], gk[2], gk[3], gk[4],
                            np.array([int(c["seed"][members[k][0]]) for k in rk]), rk,
                            arr("steps", np.float64), arr("detections", np.float64),
                            arr("truncated", bool), arr("entropy", np.float64)))
    return sorted(groups, key=Group.sort_key)


def varying_conditions(groups: Sequence[Group]) -> list[str]:
    """Names of the condition entries (duration, swept keys) that differ between groups."""
    names = [n for n, _ in groups[0].condition] if groups else []
    return [n for i, n in enumerate(names) if len({g.condition[i][1] for g in groups}) > 1]


def condition_text(g: Group, varying: Sequence[str]) -> str:
    return ", ".join(f"{n}={v}" for n, v in g.condition if n in varying)


# --- summary ---------------------------------------------------------------------------

def affected_states(res: Results, n_cells: float) -> np.ndarray:
    """(S,) bool: states within ``n_cells`` cells of the changing wall's moving part."""
    lay = res.layout
    cw = lay.changing_wall
    seg = np.array([*cw.free_end, *cw.final_free_end], dtype=np.float64)
    w, h = lay.cell_size()
    return M.states_near_segment(seg, lay.grid.nx, lay.grid.ny, w, h, n_cells)


def _delays(res: Results, g: Group, affected: np.ndarray) -> np.ndarray:
    out = np.full(len(g.run_keys), np.nan)
    for r, key in enumerate(g.run_keys):
        snap = res.snapshot(key)
        if snap is not None:
            out[r] = M.detection_delay(snap["episodes"], snap["detections"], affected,
                                       g.detections[r], g.start)
    return out


#: Summary metrics that carry a bootstrap interval (columns NAME, NAME_lo, NAME_hi).
INTERVAL_COLUMNS = ("steps_before", "peak", "recovery", "area", "false_detections",
                    "detection_delay", "truncated")


def summary_row(res: Results, g: Group, p: MetricParams, affected: np.ndarray,
                varying: Sequence[str]) -> dict[str, Any]:
    """One summary row: every metric of docs/metrics.md for one group."""
    w, s, e = p.smooth, g.start, g.end
    boot: dict[str, Any] = {"n_resamples": p.n_boot, "level": p.level, "seed": p.seed}
    before_l, after_l = res.optimal_mm
    scale = after_l / before_l if g.changes and before_l > 0 and math.isfinite(after_l) else 1.0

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
    stats = {
        "steps_before": M.bootstrap_curve_stat(g.steps, pre, **boot),
        "peak": M.bootstrap_curve_stat(g.steps, peak, **boot) if changed else nan,
        "recovery": M.bootstrap_curve_stat(g.steps, recovery, **boot) if changed else nan,
        "area": M.bootstrap_curve_stat(g.steps, area, **boot) if changed else nan,
        # without a change every detection is a false one
        "false_detections": M.bootstrap_mean(
            M.false_detections(g.detections, s if changed else g.episodes), **boot),
    }
    delays = _delays(res, g, affected) if changed else np.full(len(g.run_keys), np.nan)
    stats["detection_delay"] = M.bootstrap_mean(delays, **boot)
    stats["truncated"] = M.bootstrap_mean(M.truncated_episodes(g.truncated), **boot)

    row: dict[str, Any] = {"method": g.method, "change_kind": g.kind, "change_start": s,
                           "change_duration": g.duration}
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
    row["detected_runs"] = int(np.isfinite(delays).sum())
    row["truncated_total"] = int(g.truncated.sum())
    return row


def summarize(res: Results, groups: Sequence[Group], p: MetricParams) -> list[dict[str, Any]]:
    """One row per group (method x change kind x start x swept values)."""
    aff = affected_states(res, p.affected_cells)
    varying = varying_conditions(groups)
    return [summary_row(res, g, p, aff, varying) for g in groups]


def format_table(rows: Sequence[dict[str, Any]], metrics: Sequence[str]) -> str:
    """Summary rows as aligned text: the group columns, then ``estimate [lo, hi]`` per metric."""
    if not rows:
        return "(no groups)"
    skip = {"change_duration", "episodes", "smooth", "truncated_total", "peak_episode", "detected_runs",
            "final_level", "recovery_reference"}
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
            "false_detections": "false detections", "detection_delay": "delay (episodes)",
            "detected_runs": "detected", "recovery": "recovery (episodes)", "area": "area (steps x ep.)"}
    table = [[head.get(k, k) for k in keys]] + [[cell(r, k) for k in keys] for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(keys))]
    return "\n".join("  ".join(x.rjust(wd) if j >= len(ids) else x.ljust(wd)
                               for j, (x, wd) in enumerate(zip(row, widths, strict=True)))
                     for row in table)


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
    """The no-change entropy curve (T',) of ``g``'s method, and where it came from.

    No-change runs of the same method and condition are preferred, then of the same
    method alone; otherwise the pre-change part of that method's latest change.
    """
    same = [h for h in groups if h.method == g.method and not h.changes]
    for cand in ([h for h in same if h.condition == g.condition], same):
        if cand:
            return cand[0].entropy.mean(0), "no-change runs"
    latest = max((h for h in groups if h.method == g.method and h.changes),
                 key=lambda h: (h.condition == g.condition, h.start))
    cut = max(1, min(latest.start, latest.episodes))
    return latest.entropy.mean(0)[:cut], f"pre-change part of change at {latest.start}"


def classify_groups(groups: Sequence[Group], p: ClassifyParams) -> list[Typed]:
    out = []
    for g in groups:
        ref, text = reference_for(g, groups)
        start = g.start if g.changes else min(g.start, g.episodes)
        out.append(Typed(g, classify(g.entropy.mean(0), start, start + g.duration, ref, p), ref, text))
    return out


def classification_rows(typed: Sequence[Typed], varying: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    for t in typed:
        g, c = t.group, t.result
        r: dict[str, Any] = {"method": g.method, "change_kind": g.kind, "change_start": g.start,
                             "change_duration": g.duration}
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

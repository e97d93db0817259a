"""The typed configuration schema: YAML -> dict -> ``--set`` overrides -> validated model.

Every model is frozen and forbids unknown keys; every field documents its unit and
range. Errors are raised as :class:`ConfigError` whose message names the file and the
dotted field path, so the CLI can print it without a traceback.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from dynrl_cli.yamlio import YamlError, parse_yaml, read_yaml_file, show

#: Largest seed (numpy takes any size, but the results table stores seeds as int64).
MAX_SEED = 2**63 - 1
#: Largest episode number or step count a config may name.
MAX_COUNT = 1_000_000_000
#: Most snapshot episodes a config may list (``record.snapshot_episodes``).
MAX_SNAPSHOTS = 10_000
#: Most memory the snapshots of the runs computed at once may take, in bytes.
MAX_SNAPSHOT_BYTES = 2**30


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is meant for the user."""


class _Model(BaseModel):
    # strict: "30" is not an integer, "0.1" not a number, "yes" not a flag (an int is a
    # valid float); allow_inf_nan=False: every number is finite.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class AgentConfig(_Model):
    """The learner: tabular Q-learning with Boltzmann selection (the paper's section 2)."""

    method: Literal["QL", "PD", "DynaQ", "DynaQPlus"] = Field(
        "PD", description="QL: Q-learning alone. PD: Q-learning plus the change detector. "
                          "DynaQ, DynaQPlus: Dyna-Q and Dyna-Q+ (Sutton and Barto), Q-learning "
                          "plus planning_steps updates from a tabular model after every step.")
    alpha: float = Field(0.1, gt=0.0, le=1.0, description="Learning rate alpha_Q, in (0, 1].")
    tau: float = Field(0.1, gt=0.0, description="Boltzmann temperature tau, > 0.")
    gamma: float = Field(0.9, ge=0.0, le=1.0, description="Discount factor gamma, in [0, 1].")
    q_init: float = Field(5.0, ge=-1e6, le=1e6,
                          description="Initial Q-value of every state-action pair, in [-1e6, 1e6].")
    planning_steps: int = Field(5, ge=0, le=1000, description="DynaQ, DynaQPlus: planning "
                                "updates after every real step (0: plain Q-learning).")
    kappa: float = Field(0.001, ge=0.0, description="DynaQPlus: the bonus kappa * sqrt(steps "
                         "since the pair was last tried) added to the modelled reward.")
    goal_target: Literal["reward", "bootstrap"] = Field(
        "reward", description="The target of a step that reaches the goal: r (the default) or, eq. 1 "
                              "read literally, r + gamma max Q(goal cell, .).")


class PageHinkleyConfig(_Model):
    """Page-Hinkley test on each state's entropy samples (river's parameters)."""

    min_instances: int = Field(30, ge=1, description="Samples before a detection is possible.")
    delta: float = Field(0.005, ge=0.0, description="Magnitude of changes to tolerate.")
    threshold: float = Field(1.0, gt=0.0, description="Detection threshold lambda (river's "
                             "default 50 suits unbounded streams; the entropy lies in [0, 1]).")
    alpha: float = Field(1 - 0.0001, gt=0.0, le=1.0, description="Forgetting factor of the sums.")
    mode: Literal["up", "down", "both"] = Field(
        "up", description="Detect rises of the entropy (up), falls, or both.")


class AdwinConfig(_Model):
    """ADWIN on each state's entropy samples (river's parameters)."""

    delta: float = Field(0.002, gt=0.0, lt=1.0, description="Confidence of the cut test.")
    clock: int = Field(32, ge=1, description="Check for cuts every `clock` samples.")
    min_window_length: int = Field(5, ge=1, description="Smallest sub-window of a cut.")
    grace_period: int = Field(10, ge=0, description="Samples before the first check.")
    direction: Literal["up", "both"] = Field(
        "up", description="React to a cut to a higher mean only (up), or to any cut.")


class ModelDetectorConfig(_Model):
    """The model detector (`detector.kind: model`): the tabular model's counts of each
    (cell, action)'s outcomes (the next cell's direction, or the goal reached), fed by the
    real steps only."""

    min_count: int = Field(50, ge=1, description="Tries of a pair (s, a) before its outcomes "
                           "can surprise.")
    rare: float = Field(0.05, gt=0.0, le=1.0, description="A step surprises when its outcome "
                        "had a share below `rare` of the pair's tries.")
    drift: float = Field(0.5, ge=0.0, description="What an unsurprising step takes off the "
                         "pair's CUSUM of surprises (each surprise adds 1).")
    threshold: float = Field(4.0, gt=0.0, description="The CUSUM at which the pair's state is "
                             "detected (its counts then restart).")


class DetectorConfig(_Model):
    """The change detector of method PD (the paper's section 3 for `macd`)."""

    kind: Literal["macd", "page_hinkley", "adwin", "oracle", "periodic", "random",
                  "model"] = Field(
        "macd", description="macd: the paper's entropy-MACD; page_hinkley, adwin: rivals on the "
                            "same entropy samples; oracle: fires in the affected states at "
                            "oracle_at; periodic: fires in every state every period_episodes; "
                            "random: fires in every state at the start of an episode with "
                            "probability `rate`; model: a real step contradicts the "
                            "tabular model's counts (see `model`). What firing does is the "
                            "`reaction:` section (by default the paper's reset of Q(s, .) to "
                            "its mean).")

    theta_t: int = Field(5, ge=1, description="EMAs are updated once every theta_t entropy samples.")
    theta_m: float = Field(0.01, ge=0.0, description="Minimum rise of MACD at a detection.")
    ema_short: int = Field(12, ge=1, description="Span n of the short EMA (k = 2/(n+1)).")
    ema_long: int = Field(26, ge=2, description="Span n of the long EMA; must exceed ema_short.")
    signal: int = Field(9, ge=1, le=64, description="theta_MACD: length of the signal line.")
    signal_kind: Literal["sma", "ema"] = Field(
        "sma", description="Signal line: simple mean of the last `signal` MACD values (paper) or an EMA.")
    feed: Literal["latest", "mean"] = Field(
        "latest", description="What each EMA update is fed: the theta_t-th sample, or the mean of the theta_t samples.")
    reset_history: bool = Field(
        False, description="On detection, also forget the state's EMA/MACD history.")
    sample: Literal["greedy", "all"] = Field(
        "greedy", description="Which steps give an entropy sample: greedy ones (paper) or all.")
    reset_target: Literal["state", "state_and_incoming"] = Field(
        "state", description="On detection reset Q(s, .) to its mean (paper), or also each "
                             "neighbour's Q(s', a') whose action a' leads into s.")
    period_episodes: int = Field(500, ge=1, description="Period of the `periodic` baseline.")
    rate: float = Field(0.01, ge=0.0, le=1.0, description="`random` trigger: the probability that "
                        "an episode (after the first) triggers, in [0, 1], drawn from the run's "
                        "own trigger stream.")
    oracle_at: Literal["start", "end", "closure"] = Field(
        "start", description="When the `oracle` resets the affected states: at the change start "
                             "(t_ES), at its end (t_EE, when a gradual change is complete), or "
                             "at closure (the first episode whose shortest path for the disc "
                             "differs from the pre-change one, as `dynrl layout` prints).")
    entropy: Literal["normalised", "nats", "bits"] = Field(
        "normalised", description="Scale of the entropy the detector is fed: divided by ln |A| "
                                  "(in [0, 1], the default), in nats (natural log, unnormalised) or bits.")
    page_hinkley: PageHinkleyConfig = PageHinkleyConfig()
    adwin: AdwinConfig = AdwinConfig()
    model: ModelDetectorConfig = ModelDetectorConfig()

    @field_validator("kind", mode="before")
    @classmethod
    def _compiled_only(cls, v: Any) -> Any:
        if isinstance(v, str):  # a detector registered in Python runs only through the env
            from dynrl_cli.agents.registry import compiled_only_error

            msg = compiled_only_error(v)
            if msg:
                raise ValueError(msg)
        return v

    @model_validator(mode="after")
    def _spans(self) -> DetectorConfig:
        if self.ema_short >= self.ema_long:
            raise ValueError(
                f"ema_short ({self.ema_short}) must be smaller than ema_long ({self.ema_long})")
        return self


class ReactionConfig(_Model):
    """What method PD does when its detector fires, in each state of the scope (beyond
    the paper, whose reaction is reset: mean, scope: state)."""

    reset: Literal["mean", "zero", "q_init", "min", "none"] = Field(
        "mean", description="Q(s, .) becomes its mean (paper), 0, q_init, its minimum, or stays.")
    scope: Literal["state", "radius", "greedy_in"] = Field(
        "state", description="The states reacted in: the detected one; those within `radius` "
                             "cells of it; or it and the neighbours whose greedy action leads into it.")
    radius: int = Field(1, ge=0, le=20, description="scope radius: Chebyshev distance in cells.")
    boost_tau: float = Field(0.0, ge=0.0, description="Exploration boost: the temperature of a "
                             "reacted state right after a detection, decaying linearly to "
                             "agent.tau over `duration` (0: off).")
    bonus_kappa: float = Field(0.0, ge=0.0, description="Exploration bonus: for `duration`, actions "
                               "in a reacted state are drawn by Q(s, a) + bonus_kappa * "
                               "sqrt(steps since last tried) (0: off).")
    duration: int = Field(20, ge=1, description="Visits (or episodes) the boost and bonus last.")
    duration_unit: Literal["visits", "episodes"] = Field(
        "visits", description="What `duration` counts: visits of the state, or episodes.")
    replan_steps: int = Field(0, ge=0, le=100_000, description="Replanning: prioritised-sweeping "
                              "updates from a tabular model, from the reacted states (0: off).")
    replan_theta: float = Field(1e-4, ge=0.0, description="Replanning: smallest priority queued.")
    plan_steps: int = Field(0, ge=0, le=1000, description="Planning for a while: Dyna-Q's "
                            "planning updates after every real step, switched on by a "
                            "detection (0: off).")
    plan_episodes: int = Field(100, ge=1, description="Planning for a while: the episodes after "
                               "the detection's own that planning stays on.")


class ChangeConfig(_Model):
    """When and how the environment changes (the paper's slow extension of one wall, and other kinds)."""

    kind: Literal["extend", "abrupt", "retract", "goal", "none"] = Field(
        "extend", description="extend: the wall's free end moves linearly (paper); abrupt: the "
                              "same change in one episode; retract: extends, holds, returns; "
                              "goal: the goal area moves to the layout's goal_after; none.")
    start_episode: int = Field(1500, ge=0, le=MAX_COUNT,
                               description="t_ES, the episode (from 0) the change starts.")
    duration_episodes: int = Field(175, ge=0, le=MAX_COUNT, description="Episodes from t_ES to t_EE.")
    hold_episodes: int = Field(500, ge=0, le=MAX_COUNT,
                               description="retract: episodes the wall stays extended.")


#: World keys of earlier versions (the solver's settings), refused with a message that says so.
REMOVED_WORLD_KEYS = ("substeps", "collision_slop_mm")


class WorldConfig(_Model):
    """The room and the agent's body."""

    layout: str = Field("layouts/paper.yaml",
                        description="Layout YAML file, relative to the config file's folder, or the "
                                    "name of a layout that ships with dynrl (e.g. `paper`).")
    heading_noise_rad: float = Field(0.1, ge=0.0, le=3.2,
                                     description="Std. dev. of Gaussian heading noise, radians.")
    step_mm: float = Field(25.0, gt=0.0, le=100.0, description="Length of one move, mm.")
    agent_radius_mm: float = Field(25.0, gt=0.0, le=100.0, description="Agent radius, mm.")

    @model_validator(mode="before")
    @classmethod
    def _no_solver_settings(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key in REMOVED_WORLD_KEYS:
                if key in data:
                    raise ValueError(
                        f"{key} is no longer a setting: contact is exact (Pymunk's collision "
                        f"queries, no solver and no sub-steps); delete world.{key}")
        return data


class RecordConfig(_Model):
    """What a run saves besides the per-episode table."""

    snapshot_episodes: list[int] | None = Field(
        None, max_length=MAX_SNAPSHOTS,
        description="Episodes after which Q-table and per-state detections are saved; "
                    "default: before the change, at its end, at the end of its detection "
                    "window (200 episodes later), and the last episode. At most 10,000, "
                    "and their Q-tables must fit in 1 GB for the runs computed at once.")


class RunConfig(_Model):
    """One experiment: a method, a change schedule, and its seeds."""

    name: str = Field("run", description="A label for the experiment (letters, digits, '.', "
                      "'_' and '-'; it names the default results folder).")
    episodes: int = Field(5000, ge=1, le=10_000_000, description="Episodes per run.")
    seeds: list[int] = Field(default_factory=lambda: list(range(20)),
                             description="One run per seed; each seed in [0, 2**63 - 1].")
    max_steps: int = Field(20_000, ge=1, le=MAX_COUNT,
                           description="Step cap per episode; a cut episode is truncated.")
    agent: AgentConfig = AgentConfig()
    detector: DetectorConfig = DetectorConfig()
    reaction: ReactionConfig = ReactionConfig()
    change: ChangeConfig = ChangeConfig()
    world: WorldConfig = WorldConfig()
    record: RecordConfig = RecordConfig()

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: list[int]) -> list[int]:
        if not v:
            raise ValueError("needs at least one seed")
        if any(s < 0 for s in v):
            raise ValueError("seeds must be >= 0")
        if any(s > MAX_SEED for s in v):
            raise ValueError("seeds must be < 2**63")
        if len(set(v)) != len(v):
            raise ValueError("seeds must be distinct")
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        problem = name_problem(v)
        if problem:
            raise ValueError(problem)
        return v

    def snapshot_episodes(self) -> list[int]:
        """The episodes after which snapshots are taken, sorted, within range."""
        if self.record.snapshot_episodes is not None:
            eps = self.record.snapshot_episodes
        else:
            c = self.change
            # the last episode of the change window too (docs/metrics.md): the Q-tables
            # before and at the end of the window tell which states were visited in it
            # (the detection scores' permutation null)
            d, post = c.duration_episodes, 200
            window_end = c.start_episode + {"extend": d, "retract": 2 * d + c.hold_episodes}.get(c.kind, 0) + post
            eps = [c.start_episode - 1, c.start_episode + d, window_end - 1, self.episodes - 1]
        return sorted({e for e in eps if 0 <= e < self.episodes})


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot label an experiment (it names a folder under results/), or None."""
    if not _NAME.fullmatch(name) or ".." in name:
        return ("must be 1 to 100 letters, digits, '.', '_' or '-', starting with a letter or "
                "digit, without '..' (it names the results folder)")
    return None


#: Longest file or folder name (one path component) most file systems take, in bytes.
MAX_NAME_BYTES = 255
#: Longest path the package writes to, in bytes.
MAX_PATH_BYTES = 4000


def path_problem(raw: str) -> str | None:
    """Why ``raw`` cannot name a file or folder to write, or None when it can.

    Refused before anything is written: an empty path (it would be the working
    directory), a NUL character, a leading ``~`` (a quoted tilde is not expanded by the
    shell, so it would make a folder named ``~`` here), and names longer than the file
    system takes.
    """
    if not raw.strip():
        return "is empty; name a folder or file (use . for the working directory)"
    if "\0" in raw:
        return "holds a NUL character"
    if raw.startswith("~"):
        return ("starts with '~', which is not expanded here (a quoted ~ reaches dynrl as it "
                "is); write the full path, e.g. $HOME/...")
    if len(raw.encode(errors="surrogateescape")) > MAX_PATH_BYTES:
        return f"is longer than {MAX_PATH_BYTES} bytes"
    for part in Path(raw).parts:
        if len(part.encode(errors="surrogateescape")) > MAX_NAME_BYTES:
            return f"has a name longer than {MAX_NAME_BYTES} bytes ({show(part)})"
    return None


def checked_path(raw: str | Path, what: str = "--out") -> Path:
    """``raw`` as a Path, after :func:`path_problem`; ConfigError naming ``what``."""
    text = str(raw) if isinstance(raw, Path) else raw
    if not isinstance(text, str):
        raise ConfigError(f"{what}: needs a path (got {show(raw)})")
    problem = path_problem(text)
    if problem:
        raise ConfigError(f"{what} {show(text)}: {problem}")
    return Path(text)


def format_validation_error(exc: ValidationError, where: str, key: str | None = None) -> str:
    """Pydantic errors as one line each: ``WHERE: FIELD: PROBLEM (got VALUE)``.

    The value shown is cut short (:func:`dynrl_cli.yamlio.show`); the field is left out
    when it is ``key`` (the caller's ``where`` names it already).
    """
    lines = []
    for e in exc.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        elif e["type"] == "finite_number":
            msg = "Input should be a finite number (not .nan or .inf)"
        shown = "" if e["type"] in ("extra_forbidden", "missing") else f" (got {show(e.get('input'))})"
        lines.append(f"{where}: {msg}{shown}" if loc == key else f"{where}: {loc}: {msg}{shown}")
    return "\n".join(lines)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, raising ConfigError with the file name on any problem
    (an empty file gives an empty mapping)."""
    if not path.exists():
        raise ConfigError(f"config file not found: {path}")
    try:
        data = read_yaml_file(path)
    except YamlError as exc:
        raise ConfigError(str(exc)) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of keys to values")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str], where: str = "--set") -> dict[str, Any]:
    """Apply ``KEY=VALUE`` overrides (dotted keys, YAML values) to a nested dict copy.

    A mapping value is merged into the section it names, key by key, as a sweep's
    ``set:`` is: ``agent={tau: 0.2}`` sets ``agent.tau`` and keeps the other keys.
    """
    out = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{where} {show(item)}: expected KEY=VALUE, e.g. agent.tau=0.2")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"{where} {show(item)}: empty key")
        try:
            value = parse_yaml(raw, f"{where} {key}: value {show(raw)}") if raw.strip() else ""
        except YamlError as exc:
            raise ConfigError(str(exc)) from None
        set_dotted(out, key, value, where)
    return out


def set_dotted(data: dict[str, Any], key: str, value: Any, where: str = "--set") -> None:
    """Set ``data[a][b]... = value`` for ``key = "a.b..."``; a mapping value is merged
    into an existing section key by key."""
    parts = key.split(".")
    node = data
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where} {key}: {p} is not a section")
        node = nxt
    old = node.get(parts[-1])
    if isinstance(value, dict) and isinstance(old, dict):
        for k, v in value.items():
            set_dotted(old, str(k), v, where)
    else:
        node[parts[-1]] = value


def get_dotted(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for p in key.split("."):
        node = node[p]
    return node


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted keys: ``{agent: {tau: x}}`` -> ``{"agent.tau": x}``
    (an empty mapping stays a value)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def validate_run_config(data: dict[str, Any], where: str) -> RunConfig:
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where)) from None


def load_run_config(path: str | Path, overrides: list[str] | None = None,
                    allow_empty: bool = True) -> tuple[RunConfig, Path]:
    """Load a run config file with overrides; return it and the folder it came from.

    With ``allow_empty=False`` (``dynrl run``) an empty file is refused: it would run the
    whole default experiment (20 seeds of 5000 episodes), which is rarely what an empty
    file means. (``dynrl config show`` of an empty file prints the defaults.)
    """
    p = Path(path)
    raw = read_yaml(p)
    if not raw and not allow_empty:
        raise ConfigError(f"{p} is empty; write at least one key (e.g. name: my-run; every "
                          "other key has a default, see dynrl config show)")
    data = apply_overrides(raw, overrides or [])
    return validate_run_config(data, str(p)), p.resolve().parent


def resolve_layout_path(cfg: RunConfig, base_dir: Path) -> Path:
    """The layout file of ``cfg``: relative paths are taken from the config's folder,
    then from the working directory."""
    lp = Path(cfg.world.layout)
    if lp.is_absolute():
        return lp
    for cand in (base_dir / lp, Path.cwd() / lp):
        if cand.is_file():
            return cand.resolve()
    from dynrl_cli import packaged

    shipped = packaged.find(cfg.world.layout, layout=True)  # a layout that ships, by name
    if shipped.is_file():
        return shipped.resolve()
    return (base_dir / lp).resolve()


#: Fields added after results were first keyed: left out of the hash at their default, so
#: every config that does not use them keeps its hash (and its results their keys).
_HASH_NEW_FIELDS = (("agent", "planning_steps"), ("agent", "kappa"), ("agent", "goal_target"),
                    ("detector", "entropy"), ("detector", "rate"), ("detector", "model"),
                    ("reaction",))


def _drop_new_defaults(d: dict[str, Any]) -> None:
    base = RunConfig().model_dump(mode="json")
    for path in _HASH_NEW_FIELDS:
        node, ref = d, base
        for p in path[:-1]:
            node, ref = node[p], ref[p]
        if node.get(path[-1]) == ref[path[-1]]:
            node.pop(path[-1], None)


def config_hash(cfg: RunConfig, layout_text: str) -> str:
    """A short stable hash of everything that determines a run except its seed.

    The layout enters by content, not path, so the same experiment hashes the same on
    any machine.
    """
    d = cfg.model_dump(mode="json")
    d.pop("seeds")
    d.pop("name")
    _drop_new_defaults(d)
    d["world"]["layout"] = hashlib.sha256(layout_text.encode()).hexdigest()
    blob = json.dumps(d, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


def check_fields(model: type[_Model], where: str, **values: Any) -> _Model:
    """Validate ``values`` as a ``model`` (e.g. an env's arguments as a WorldConfig), with
    the ranges and finiteness rules of the config schema.

    Raises:
        ConfigError: one line per problem, naming ``where`` and the field.
    """
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where)) from None


def config_warnings(cfg: RunConfig) -> list[str]:
    """Settings that are legal but probably a mistake, one sentence each."""
    out = []
    c = cfg.change
    if c.kind != "none" and c.start_episode >= cfg.episodes:
        out.append(f"change.start_episode ({c.start_episode}) is not before the last episode "
                   f"({cfg.episodes - 1}): the environment never changes")
    elif c.kind in ("extend", "retract") and c.start_episode + c.duration_episodes >= cfg.episodes:
        out.append(f"the change ends at episode {c.start_episode + c.duration_episodes}, after "
                   f"the last episode ({cfg.episodes - 1}): it is cut short")
    return out


def is_sweep(path: Path) -> bool:
    """Whether a YAML file is a sweep file (it names a ``base`` run config) rather than a
    run config; a file that does not read is not a sweep (the run config's reader then
    reports what is wrong with it)."""
    try:
        data = read_yaml(path)
    except ConfigError:
        return False
    return isinstance(data, dict) and "base" in data

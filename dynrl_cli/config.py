"""The typed configuration schema: YAML -> dict -> ``--set`` overrides -> validated model.

Every model is frozen and forbids unknown keys; every field documents its unit and
range. Errors are raised as :class:`ConfigError` whose message names the file and the
dotted field path, so the CLI can print it without a traceback.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is meant for the user."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AgentConfig(_Model):
    """The learner (SPEC section 2)."""

    method: Literal["QL", "PD"] = Field(
        "PD", description="QL: Q-learning alone. PD: Q-learning plus the change detector.")
    alpha: float = Field(0.1, gt=0.0, le=1.0, description="Learning rate alpha_Q, in (0, 1].")
    tau: float = Field(0.1, gt=0.0, description="Boltzmann temperature tau, > 0.")
    gamma: float = Field(0.9, ge=0.0, le=1.0, description="Discount factor gamma, in [0, 1].")
    q_init: float = Field(5.0, description="Initial Q-value of every state-action pair.")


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


class DetectorConfig(_Model):
    """The change detector of method PD (SPEC section 3 for the paper's `macd`)."""

    kind: Literal["macd", "page_hinkley", "adwin", "oracle", "periodic"] = Field(
        "macd", description="macd: the paper's entropy-MACD; page_hinkley, adwin: rivals on the "
                            "same entropy samples; oracle: resets the affected states at the "
                            "change start; periodic: resets every state every period_episodes.")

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
    oracle_at: Literal["start", "end", "closure"] = Field(
        "start", description="When the `oracle` resets the affected states: at the change start "
                             "(t_ES), at its end (t_EE, when a gradual change is complete), or "
                             "at closure (the first episode whose shortest path for the disc "
                             "differs from the pre-change one, as `dynrl layout` prints).")
    page_hinkley: PageHinkleyConfig = PageHinkleyConfig()
    adwin: AdwinConfig = AdwinConfig()

    @model_validator(mode="after")
    def _spans(self) -> DetectorConfig:
        if self.ema_short >= self.ema_long:
            raise ValueError(
                f"ema_short ({self.ema_short}) must be smaller than ema_long ({self.ema_long})")
        return self


class ChangeConfig(_Model):
    """When and how the environment changes (SPEC section 1, change schedule)."""

    kind: Literal["extend", "abrupt", "retract", "goal", "none"] = Field(
        "extend", description="extend: the wall's free end moves linearly (paper); abrupt: the "
                              "same change in one episode; retract: extends, holds, returns; "
                              "goal: the goal area moves to the layout's goal_after; none.")
    start_episode: int = Field(1500, ge=0, description="t_ES, the episode (from 0) the change starts.")
    duration_episodes: int = Field(175, ge=0, description="Episodes from t_ES to t_EE.")
    hold_episodes: int = Field(500, ge=0, description="retract: episodes the wall stays extended.")


class WorldConfig(_Model):
    """The room and the agent's body."""

    layout: str = Field("layouts/paper.yaml",
                        description="Layout YAML file, relative to the config file's folder.")
    heading_noise_rad: float = Field(0.1, ge=0.0, le=3.2,
                                     description="Std. dev. of Gaussian heading noise, radians.")
    step_mm: float = Field(25.0, gt=0.0, le=100.0, description="Length of one move, mm.")
    agent_radius_mm: float = Field(25.0, gt=0.0, le=100.0, description="Agent radius, mm.")
    substeps: int = Field(20, ge=1, le=100, description="Pymunk sub-steps per move; a contact that "
                          "starts during a move is found up to step_mm / substeps late.")
    collision_slop_mm: float = Field(0.01, ge=0.0, le=1.0,
                                     description="Overlap Pymunk tolerates at a contact, mm.")


class RecordConfig(_Model):
    """What a run saves besides the per-episode table."""

    snapshot_episodes: list[int] | None = Field(
        None, description="Episodes after which Q-table and per-state detections are saved; "
                          "default: before the change, at its end, and the last episode.")


class RunConfig(_Model):
    """One experiment: a method, a change schedule, and its seeds."""

    name: str = Field("run", description="A label for the experiment.")
    episodes: int = Field(5000, ge=1, le=10_000_000, description="Episodes per run.")
    seeds: list[int] = Field(default_factory=lambda: list(range(20)),
                             description="One run per seed; each seed >= 0.")
    max_steps: int = Field(20_000, ge=1, description="Step cap per episode; a cut episode is truncated.")
    agent: AgentConfig = AgentConfig()
    detector: DetectorConfig = DetectorConfig()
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
        if len(set(v)) != len(v):
            raise ValueError("seeds must be distinct")
        return v

    def snapshot_episodes(self) -> list[int]:
        """The episodes after which snapshots are taken, sorted, within range."""
        if self.record.snapshot_episodes is not None:
            eps = self.record.snapshot_episodes
        else:
            c = self.change
            eps = [c.start_episode - 1, c.start_episode + c.duration_episodes, self.episodes - 1]
        return sorted({e for e in eps if 0 <= e < self.episodes})


def format_validation_error(exc: ValidationError, where: str) -> str:
    lines = []
    for e in exc.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        inp = e.get("input")
        shown = "" if e["type"] in ("extra_forbidden", "missing") else f" (got {inp!r})"
        lines.append(f"{where}: {loc}: {msg}{shown}")
    return "\n".join(lines)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, raising ConfigError with the file name on any problem."""
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path} is not valid YAML{at}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path} is not a text file") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of keys to values")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str], where: str = "--set") -> dict[str, Any]:
    """Apply ``KEY=VALUE`` overrides (dotted keys, YAML values) to a nested dict copy."""
    out = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{where} {item!r}: expected KEY=VALUE, e.g. agent.tau=0.2")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"{where} {item!r}: empty key")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            raise ConfigError(f"{where} {key}: value {raw!r} is not valid YAML") from None
        set_dotted(out, key, value, where)
    return out


def set_dotted(data: dict[str, Any], key: str, value: Any, where: str = "--set") -> None:
    parts = key.split(".")
    node = data
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where} {key}: {p} is not a section")
        node = nxt
    node[parts[-1]] = value


def get_dotted(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for p in key.split("."):
        node = node[p]
    return node


def validate_run_config(data: dict[str, Any], where: str) -> RunConfig:
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where)) from None


def load_run_config(path: str | Path, overrides: list[str] | None = None) -> tuple[RunConfig, Path]:
    """Load a run config file with overrides; return it and the folder it came from."""
    p = Path(path)
    data = apply_overrides(read_yaml(p), overrides or [])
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
    return (base_dir / lp).resolve()


def config_hash(cfg: RunConfig, layout_text: str) -> str:
    """A short stable hash of everything that determines a run except its seed.

    The layout enters by content, not path, so the same experiment hashes the same on
    any machine.
    """
    d = cfg.model_dump(mode="json")
    d.pop("seeds")
    d.pop("name")
    d["world"]["layout"] = hashlib.sha256(layout_text.encode()).hexdigest()
    blob = json.dumps(d, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:12]

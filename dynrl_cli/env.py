"""The dynamic path-planning room as a Gymnasium environment (one run, batch of one).

It uses the same pieces as the batch engine: the free-move test of
:mod:`dynrl_cli.world.motion`, and Pymunk's queries through
:class:`dynrl_cli.world.physics.ContactSpace` for moves that may touch a wall (the same
compiled move the engine makes). The changing wall follows its schedule
(:class:`~dynrl_cli.world.schedule.ChangeSchedule`, ``env.unwrapped.schedule``) over
the episodes counted across ``reset`` calls.

The arguments are checked against the same ranges as the configuration schema
(:mod:`dynrl_cli.config`): :func:`check_env_args` builds the config models from them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pydantic import ValidationError

# ENV_ID and REGISTER_KWARGS (the arguments of the env's ``gymnasium.register``) live in a
# leaf module, so that registering loads nothing; they are re-exported here
from dynrl_cli._envspec import ENV_ID, REGISTER_KWARGS  # noqa: F401
from dynrl_cli._gymreg import register as _register_env
from dynrl_cli.world.layout import DEFAULT_LAYOUT, GOAL_REWARD, load_layout
from dynrl_cli.world.motion import cell_of, geometry_array, move_is_free
from dynrl_cli.world.physics import NATIVE, ContactSpace, native_move
from dynrl_cli.world.schedule import ChangeSchedule
from dynrl_cli.world.validate import validate_layout

#: ``obs_scale`` values: the agent centre in mm (float64), or in [0, 1] / [-1, 1] (float32).
OBS_SCALES = ("mm", "unit", "symmetric")

#: The prefix of the env's own ``info`` keys (no library uses it).
INFO_PREFIX = "dynrl/"

#: The change arguments' defaults: a ``schedule=`` object replaces them.
CHANGE_DEFAULTS = {"change_start_episode": 1500, "change_duration_episodes": 175,
                   "change_kind": "extend", "change_hold_episodes": 500}

#: The config field (section, name) behind each env argument: the env takes the ranges
#: of the configuration schema, so both accept exactly the same values.
ARG_FIELDS: dict[str, tuple[str, str]] = {
    "change_start_episode": ("change", "start_episode"),
    "change_duration_episodes": ("change", "duration_episodes"),
    "change_kind": ("change", "kind"),
    "change_hold_episodes": ("change", "hold_episodes"),
    "heading_noise_rad": ("world", "heading_noise_rad"),
    "max_steps": ("", "max_steps"),
    "step_mm": ("world", "step_mm"),
    "agent_radius_mm": ("world", "agent_radius_mm"),
}


def check_env_args(who: str, **args: Any) -> Any:
    """Validate env arguments by building the config models from them.

    Returns the validated :class:`~dynrl_cli.config.RunConfig` (its ``change``,
    ``world`` and ``max_steps`` hold the arguments). Raises ``ValueError`` naming the
    argument and what is allowed, as the CLI does for the config field.
    """
    from dynrl_cli.config import RunConfig

    data: dict[str, Any] = {"seeds": [0]}
    for name, value in args.items():
        section, field = ARG_FIELDS[name]
        if isinstance(value, bool | np.bool_):
            raise ValueError(f"{who}: {name} must be a number, got {value!r}")
        if isinstance(value, np.generic):
            value = value.item()
        if name != "change_kind" and not isinstance(value, int | float):
            raise ValueError(f"{who}: {name} must be a number, got {value!r}"[:200])
        if isinstance(value, int) and not -2**62 < value < 2**62:
            raise ValueError(f"{who}: {name} is too large (got {value:.3g})")
        (data.setdefault(section, {}) if section else data)[field] = value
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        by_loc: dict[tuple[str, ...], str] = {(s, f) if s else (f,): n
                                               for n, (s, f) in ARG_FIELDS.items()}
        lines = []
        for e in exc.errors():
            loc = tuple(str(x) for x in e["loc"])
            name = by_loc.get(loc, ".".join(loc))
            msg = e["msg"].removeprefix("Value error, ")
            shown = repr(e.get("input"))
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            lines.append(f"{who}: {name}: {msg} (got {shown})")
        raise ValueError("\n".join(lines)) from None


def make_schedule(who: str, schedule: ChangeSchedule | None, cfg: Any,
                  given: dict[str, Any]) -> ChangeSchedule:
    """The env's schedule: ``schedule`` if given (then no ``change_*`` argument may differ
    from its default), else a new one from the validated change arguments ``cfg.change``."""
    if schedule is None:
        ch = cfg.change
        return ChangeSchedule(ch.kind, int(ch.start_episode), int(ch.duration_episodes),
                              int(ch.hold_episodes))
    if not isinstance(schedule, ChangeSchedule):
        raise ValueError(f"{who}: schedule must be a ChangeSchedule, got {type(schedule).__name__}")
    clash = [k for k, v in given.items() if v != CHANGE_DEFAULTS[k]]
    if clash:
        raise ValueError(f"{who}: give the change either as a schedule or as change_* arguments, "
                         f"not both (got schedule= and {', '.join(clash)})")
    check_env_args(who, change_start_episode=schedule.start_episode,
                   change_duration_episodes=schedule.duration_episodes,
                   change_kind=schedule.kind, change_hold_episodes=schedule.hold_episodes)
    return schedule


def check_obs_options(who: str, obs_scale: Any, obs_wall: Any, change_signal: Any) -> None:
    """``obs_scale`` is one of :data:`OBS_SCALES`; the two flags are bools."""
    if obs_scale not in OBS_SCALES:
        raise ValueError(f"{who}: obs_scale must be one of {', '.join(OBS_SCALES)}, got {obs_scale!r}")
    for name, v in (("obs_wall", obs_wall), ("change_signal", change_signal)):
        if not isinstance(v, bool | np.bool_):
            raise ValueError(f"{who}: {name} must be True or False, got {v!r}")


def observation_box(width: float, height: float, obs_scale: str, obs_wall: bool) -> spaces.Box:
    """The observation space of one env: the centre (x, y), then the change's progress
    if ``obs_wall``; in mm (float64) or scaled to [0, 1] or [-1, 1] (float32)."""
    dtype: type[np.floating[Any]] = np.float64 if obs_scale == "mm" else np.float32
    if obs_scale == "mm":
        low, high = [0.0, 0.0], [width, height]
    else:
        lo = 0.0 if obs_scale == "unit" else -1.0
        low, high = [lo, lo], [1.0, 1.0]
    if obs_wall:
        low, high = low + [0.0], high + [1.0]
    return spaces.Box(low=np.array(low, dtype=dtype), high=np.array(high, dtype=dtype), dtype=dtype)


def scale_obs(pos: np.ndarray, width: float, height: float, obs_scale: str) -> np.ndarray:
    """Centres ``pos`` (..., 2) in mm as the observation of ``obs_scale``."""
    if obs_scale == "mm":
        return pos.copy()
    u = pos / np.array([width, height])
    return (u if obs_scale == "unit" else 2.0 * u - 1.0).astype(np.float32)


def check_episode(who: str, value: Any) -> int:
    """``options["episode"]`` of ``reset``: an episode number, in the range of
    ``change.start_episode``."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{who}: options['episode'] must be an integer >= 0, got {value!r}")
    try:
        cfg = check_env_args(who, change_start_episode=value)
    except ValueError as exc:
        raise ValueError(str(exc).replace("change_start_episode", "options['episode']")) from None
    return int(cfg.change.start_episode)


def _has_pygame() -> bool:
    import importlib.util

    return importlib.util.find_spec("pygame") is not None


class DynamicPathPlanningEnv(gym.Env[np.ndarray, np.int64]):
    """A 50 mm disc crosses a walled room to a goal while one wall slowly extends.

    ## Action space
    ``Discrete(8)``: move ``step_mm`` in direction ``action * 45`` degrees (0 = +x,
    counter-clockwise), plus Gaussian heading noise of std ``heading_noise_rad``.

    ## Observation space
    ``Box(0, [width, height], (2,), float64)``: the agent centre (x, y) in mm. With
    ``obs_scale="unit"`` (or ``"symmetric"``) the centre divided by the room's size, in
    [0, 1] (or mapped to [-1, 1]), float32. With ``obs_wall=True`` a third entry: the
    change's progress in [0, 1]
    (:attr:`~dynrl_cli.world.schedule.ChangeSchedule.progress`: the changing wall's
    fraction of its move; for ``change_kind="goal"`` 1 once the goal area has moved).

    ## Reward
    ``10`` (:data:`~dynrl_cli.world.layout.GOAL_REWARD`, as in the engine) on the step
    whose end position lies in the goal area, else ``0``.

    ## Starting state
    The layout's start point (default (450, 50)).

    ## Episode end
    Terminated when the agent centre is inside the goal area; truncated after
    ``max_steps`` steps. ``gym.make`` also wraps the env in ``TimeLimit`` with the
    registered ``max_episode_steps`` (20000, the default ``max_steps``), or the one given
    to ``gym.make``; whichever limit is reached first truncates.

    ## The schedule
    ``schedule`` (:class:`~dynrl_cli.world.schedule.ChangeSchedule`) counts the episodes
    across ``reset`` calls and says where the change is (``schedule.episode``,
    ``.progress``, ``.phase``); ``schedule.set_episode(n)`` makes the next ``reset()``
    start episode ``n``. ``reset(seed=...)`` seeds the heading noise and does not rewind
    the count; ``reset(options={"rewind": True})`` starts at episode 0 again,
    ``reset(options={"episode": e})`` at episode ``e``. Pass one schedule to several envs
    (``schedule=``) and they share the count.

    ## Arguments
    ``layout`` (path to a layout YAML; default: the paper room),
    ``change_start_episode`` (1500), ``change_duration_episodes`` (175),
    ``change_kind`` ("extend", "abrupt", "retract", "goal" or "none"),
    ``change_hold_episodes`` (500, for "retract"), ``heading_noise_rad`` (0.1),
    ``max_steps`` (20000), ``step_mm`` (25), ``agent_radius_mm`` (25),
    ``schedule`` (a :class:`~dynrl_cli.world.schedule.ChangeSchedule` instead of the
    ``change_*`` arguments; shared by every env it is given to), ``obs_scale`` ("mm",
    "unit" or "symmetric"), ``obs_wall`` (False), ``change_signal`` (False).

    Each is checked against the range of its configuration field (``change.*``,
    ``world.*``, ``max_steps``; see :func:`check_env_args`); a bad value raises
    ``ValueError`` naming the argument. ``change_kind="goal"`` needs a layout with a
    ``goal_after`` area.

    ``info`` holds ``change_episode`` (the schedule's episode, 0-based, counted across
    resets; not ``episode``, the key where Gymnasium's and Stable-Baselines3's wrappers
    put their episode statistics), ``wall_end_x``, ``state`` (the 20 x 20 grid cell of
    the centre), ``steps`` (in this episode), and under the ``dynrl/`` prefix
    ``dynrl/episode`` (the same episode), ``dynrl/progress`` and ``dynrl/phase`` (of
    this episode, see :class:`~dynrl_cli.world.schedule.ChangeSchedule`). With
    ``change_signal=True`` also ``dynrl/changed``: True in the info of the reset and of
    the first step of an episode whose wall or goal differs from this env's previous
    episode's, else False.

    After an episode has ended, ``step`` raises ``RuntimeError`` until ``reset``.
    """

    # "human" (a pygame window) where pygame is installed (the render extra)
    metadata = {"render_modes": ["rgb_array", *(["human"] if _has_pygame() else [])], "render_fps": 10}

    def __init__(self, layout: str | Path | None = None, change_start_episode: int = 1500,
                 change_duration_episodes: int = 175, change_kind: str = "extend",
                 change_hold_episodes: int = 500,
                 heading_noise_rad: float = 0.1, max_steps: int = 20_000,
                 step_mm: float = 25.0, agent_radius_mm: float = 25.0,
                 render_mode: str | None = None, schedule: ChangeSchedule | None = None,
                 obs_scale: str = "mm", obs_wall: bool = False,
                 change_signal: bool = False) -> None:
        who = "DynamicPathPlanningEnv"
        check_obs_options(who, obs_scale, obs_wall, change_signal)
        cfg = check_env_args(
            "DynamicPathPlanningEnv", change_start_episode=change_start_episode,
            change_duration_episodes=change_duration_episodes, change_kind=change_kind,
            change_hold_episodes=change_hold_episodes, heading_noise_rad=heading_noise_rad,
            max_steps=max_steps, step_mm=step_mm, agent_radius_mm=agent_radius_mm)
        w = cfg.world
        self.schedule = make_schedule(who, schedule, cfg, {
            "change_start_episode": change_start_episode,
            "change_duration_episodes": change_duration_episodes,
            "change_kind": change_kind, "change_hold_episodes": change_hold_episodes})
        agent_radius_mm = float(w.agent_radius_mm)
        self.layout = load_layout(layout or DEFAULT_LAYOUT)
        validate_layout(self.layout, agent_radius_mm)
        if self.schedule.kind == "goal" and self.layout.goal_after is None:
            raise ValueError("DynamicPathPlanningEnv: change_kind 'goal' needs a layout with a "
                             "goal_after area")
        self.obs_scale = obs_scale
        self.obs_wall = bool(obs_wall)
        self.change_signal = bool(change_signal)
        self.sigma = float(w.heading_noise_rad)
        self.max_steps = int(cfg.max_steps)
        self.step_mm = float(w.step_mm)
        self.render_mode = render_mode
        lay = self.layout
        self.physics = ContactSpace(lay, 1, agent_radius_mm)
        self._h = self.physics.handles if NATIVE else None
        self._fword = self.physics.filter_word(0)
        self._g = geometry_array(lay, self.step_mm, agent_radius_mm)
        self._segs = lay.fixed_segments()
        self.action_space = spaces.Discrete(8)
        self.observation_space = observation_box(lay.room.width, lay.room.height, obs_scale,
                                                 self.obs_wall)
        self._episode = -1
        self._world: tuple[float, bool] | None = None  # this env's last episode's wall, goal
        self._changed_left = 0  # infos that still say dynrl/changed
        self._pos = np.array(lay.start, dtype=np.float64)
        self._steps = 0
        self._over = False
        self._wall = lay.changing_segment(0.0)
        self._goal = lay.goal

    @property
    def start_state(self) -> int:
        """The grid cell of the start point (``info["state"]`` at a reset)."""
        return int(cell_of(self._g, self.layout.start[0], self.layout.start[1]))

    def _obs(self) -> np.ndarray:
        room = self.layout.room
        xy = scale_obs(self._pos, room.width, room.height, self.obs_scale)
        if not self.obs_wall:
            return xy
        return np.append(xy, np.array(self.schedule.progress_at(self._episode), dtype=xy.dtype))

    def _info(self) -> dict[str, Any]:
        e, sch = self._episode, self.schedule
        info = {"change_episode": e, "wall_end_x": float(self._wall[2]),
                "state": int(cell_of(self._g, self._pos[0], self._pos[1])),
                "steps": self._steps, "dynrl/episode": e,
                "dynrl/progress": sch.progress_at(e), "dynrl/phase": sch.phase_at(e)}
        if self.change_signal:
            info["dynrl/changed"] = self._changed_left > 0
            self._changed_left = max(self._changed_left - 1, 0)
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        sch = self.schedule
        if options and options.get("rewind"):
            sch.rewind()
        if options and "episode" in options:
            sch.set_episode(check_episode("reset", options["episode"]))
        self._episode = sch.begin()
        world = (sch.wall_progress_at(self._episode), sch.goal_moved_at(self._episode))
        self._changed_left = 2 if self._world is not None and world != self._world else 0
        self._world = world
        self._wall = self.layout.changing_segment(world[0])
        moved = world[1]
        self._goal = (self.layout.goal_after if moved and self.layout.goal_after is not None
                      else self.layout.goal)
        self.physics.set_changing_wall(0, self._wall)
        self._pos = np.array(self.layout.start, dtype=np.float64)
        self._steps = 0
        self._over = False
        return self._obs(), self._info()

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                   dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an int in 0..7, got {action!r}")
        if self._episode < 0:
            raise RuntimeError("call reset() before step()")
        if self._over:
            raise RuntimeError("the episode has ended (terminated or truncated); call reset() "
                               "before step()")
        theta = int(action) * (math.pi / 4) + self.sigma * float(self.np_random.standard_normal())
        dx, dy = self.step_mm * math.cos(theta), self.step_mm * math.sin(theta)
        x, y = float(self._pos[0]), float(self._pos[1])
        if move_is_free(self._g, self._segs, self._wall, x, y, dx, dy):
            self._pos = np.array((x + dx, y + dy))
        elif self._h is not None:
            ph = self.physics
            self._pos = np.array(native_move(self._h, ph.hits, ph.normals, ph.point_info, self._fword,
                                             ph.radius, x, y, dx, dy))
        else:  # pragma: no cover - platforms without the compiled calls
            self._pos = np.array(self.physics.move(0, x, y, dx, dy))
        self._steps += 1
        gl = self._goal
        terminated = bool(gl.x_min <= self._pos[0] <= gl.x_max
                          and gl.y_min <= self._pos[1] <= gl.y_max)
        truncated = (not terminated) and self._steps >= self.max_steps
        self._over = terminated or truncated
        return self._obs(), GOAL_REWARD if terminated else 0.0, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the room as an RGB array; ``human``: the same picture in a window
        (needs pygame: the ``render`` extra), returning None."""
        if self.render_mode not in ("rgb_array", "human"):
            return None
        from dynrl_cli.world.render import render_rgb

        img = render_rgb(self.layout, self._wall, self._pos, self.physics.radius, goal=self._goal)
        if self.render_mode == "human":
            from dynrl_cli.world.render import HumanWindow

            window: HumanWindow | None = getattr(self, "_window", None)
            if window is None:
                window = HumanWindow(int(self.metadata["render_fps"]))
                self._window: HumanWindow | None = window
            window.show(img)
            return None
        return img

    def close(self) -> None:
        window = getattr(self, "_window", None)
        if window is not None:
            window.close()
            self._window = None
        super().close()


_register_env()  # dynrl/DynamicPathPlanning-v0, in whatever order the modules were imported

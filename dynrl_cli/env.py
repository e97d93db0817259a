"""The dynamic path-planning room as a Gymnasium environment (one run, batch of one).

It uses the same pieces as the batch engine: the free-move test of
:mod:`dynrl_cli.world.motion`, and Pymunk's queries through
:class:`dynrl_cli.world.physics.ContactSpace` for moves that may touch a wall (the same
compiled move the engine makes). The changing wall follows its schedule over the
episodes counted across ``reset`` calls.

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

from dynrl_cli._gymreg import register as _register_env
from dynrl_cli.world.layout import DEFAULT_LAYOUT, GOAL_REWARD, load_layout
from dynrl_cli.world.motion import cell_of, geometry_array, move_is_free
from dynrl_cli.world.physics import NATIVE, ContactSpace, native_move
from dynrl_cli.world.schedule import KINDS, goal_moved, wall_progress
from dynrl_cli.world.validate import validate_layout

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
    ``Box(0, [width, height], (2,), float64)``: the agent centre (x, y) in mm.

    ## Reward
    ``10`` (:data:`~dynrl_cli.world.layout.GOAL_REWARD`, as in the engine) on the step
    whose end position lies in the goal area, else ``0``.

    ## Starting state
    The layout's start point (default (450, 50)).

    ## Episode end
    Terminated when the agent centre is inside the goal area; truncated after
    ``max_steps`` steps.

    ## Arguments
    ``layout`` (path to a layout YAML; default: the paper room),
    ``change_start_episode`` (1500), ``change_duration_episodes`` (175),
    ``change_kind`` ("extend", "abrupt", "retract", "goal" or "none"),
    ``change_hold_episodes`` (500, for "retract"), ``heading_noise_rad`` (0.1),
    ``max_steps`` (20000), ``step_mm`` (25), ``agent_radius_mm`` (25).

    Each is checked against the range of its configuration field (``change.*``,
    ``world.*``, ``max_steps``; see :func:`check_env_args`); a bad value raises
    ``ValueError`` naming the argument. ``change_kind="goal"`` needs a layout with a
    ``goal_after`` area.

    ``info`` holds ``change_episode`` (the schedule's episode, 0-based, counted across
    resets; not ``episode``, the key where Gymnasium's and Stable-Baselines3's wrappers
    put their episode statistics), ``wall_end_x``, ``state`` (the 20 x 20 grid cell of
    the centre) and ``steps`` (in this episode).

    After an episode has ended, ``step`` raises ``RuntimeError`` until ``reset``.
    """

    # "human" (a pygame window) where pygame is installed (the render extra)
    metadata = {"render_modes": ["rgb_array", *(["human"] if _has_pygame() else [])], "render_fps": 10}

    def __init__(self, layout: str | Path | None = None, change_start_episode: int = 1500,
                 change_duration_episodes: int = 175, change_kind: str = "extend",
                 change_hold_episodes: int = 500,
                 heading_noise_rad: float = 0.1, max_steps: int = 20_000,
                 step_mm: float = 25.0, agent_radius_mm: float = 25.0,
                 render_mode: str | None = None) -> None:
        cfg = check_env_args(
            "DynamicPathPlanningEnv", change_start_episode=change_start_episode,
            change_duration_episodes=change_duration_episodes, change_kind=change_kind,
            change_hold_episodes=change_hold_episodes, heading_noise_rad=heading_noise_rad,
            max_steps=max_steps, step_mm=step_mm, agent_radius_mm=agent_radius_mm)
        ch, w = cfg.change, cfg.world
        agent_radius_mm = float(w.agent_radius_mm)
        self.layout = load_layout(layout or DEFAULT_LAYOUT)
        validate_layout(self.layout, agent_radius_mm)
        if ch.kind == "goal" and self.layout.goal_after is None:
            raise ValueError("DynamicPathPlanningEnv: change_kind 'goal' needs a layout with a "
                             "goal_after area")
        self.change_start = int(ch.start_episode)
        self.change_duration = int(ch.duration_episodes)
        self.change_hold = int(ch.hold_episodes)
        self.change_kind = KINDS[ch.kind]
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
        self.observation_space = spaces.Box(
            low=np.zeros(2), high=np.array([lay.room.width, lay.room.height]), dtype=np.float64)
        self._episode = -1
        self._pos = np.array(lay.start, dtype=np.float64)
        self._steps = 0
        self._over = False
        self._wall = lay.changing_segment(0.0)
        self._goal = lay.goal

    def _wall_at(self, episode: int) -> np.ndarray:
        p = wall_progress(self.change_kind, episode, self.change_start, self.change_duration,
                          self.change_hold)
        return self.layout.changing_segment(float(p))

    def _info(self) -> dict[str, Any]:
        return {"change_episode": self._episode, "wall_end_x": float(self._wall[2]),
                "state": int(cell_of(self._g, self._pos[0], self._pos[1])),
                "steps": self._steps}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._episode = -1
        self._episode += 1
        if options and "episode" in options:
            self._episode = check_episode("reset", options["episode"])
        self._wall = self._wall_at(self._episode)
        moved = goal_moved(self.change_kind, self._episode, self.change_start)
        self._goal = (self.layout.goal_after if moved and self.layout.goal_after is not None
                      else self.layout.goal)
        self.physics.set_changing_wall(0, self._wall)
        self._pos = np.array(self.layout.start, dtype=np.float64)
        self._steps = 0
        self._over = False
        return self._pos.copy(), self._info()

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
        return self._pos.copy(), GOAL_REWARD if terminated else 0.0, terminated, truncated, self._info()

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

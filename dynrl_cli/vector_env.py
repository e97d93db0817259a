"""The room as a native Gymnasium vector env: all sub-envs stepped in one compiled call.

``gymnasium.make_vec("dynrl/DynamicPathPlanning-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` builds :class:`DynamicPathPlanningVectorEnv`.
One step of all ``N`` sub-envs is one compiled call (:func:`_step_all`): every heading,
the free-move test of :mod:`dynrl_cli.world.motion`, the query-based move
(:func:`~dynrl_cli.world.physics.native_move`) of each sub-env whose move may touch a
wall, and every goal test, step cap, reward and grid cell. Python only draws heading
noise in blocks, resets ended episodes and copies the results out.

Each sub-env has its own Pymunk space of walls (its changing wall follows its own
episodes). A move is a pure function of the position, the displacement and the walls, so
a sub-env moves exactly as the single env does. Any ``N`` works.

Sub-env ``i`` is the single :class:`~dynrl_cli.env.DynamicPathPlanningEnv` with the
same arguments and the same seed, move for move: the same heading-noise stream (drawn
in blocks from the same generator), the same schedule over its own episodes, the same
Pymunk queries on a space built the same way. Autoreset follows Gymnasium 1.x's default
``AutoresetMode.NEXT_STEP``: the step after an episode ends resets that sub-env (its
action is ignored, reward 0, the observation and ``info`` of the reset).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from dynrl_cli.env import check_env_args, check_episode
from dynrl_cli.world import motion as M
from dynrl_cli.world.layout import DEFAULT_LAYOUT, GOAL_REWARD, load_layout
from dynrl_cli.world.physics import N_H, NATIVE, ContactSpace, native_move
from dynrl_cli.world.schedule import KINDS, goal_moved, wall_progress
from dynrl_cli.world.validate import validate_layout

NOISE_BLOCK = 1024  # heading-noise draws taken from each sub-env's generator at a time



@nb.njit(cache=True)
def _moves(g: np.ndarray, segs: np.ndarray, walls: np.ndarray, pos: np.ndarray,
           actions: np.ndarray, moving: np.ndarray, noise: np.ndarray, cursor: np.ndarray,
           sigma: float, step_len: float, h: np.ndarray, fwords: np.ndarray, hits: np.ndarray,
           nrm: np.ndarray, pq: np.ndarray) -> None:
    """The heading and move of every moving sub-env, as the single env computes them: a
    free move ends at p + d, any other is sub-env i's query-based move in its own space
    (handles ``h[i]``, filter word ``fwords[i]``; ``hits``, ``nrm``, ``pq`` are scratch)."""
    dtheta = math.pi / 4
    radius = g[M.G_RADIUS]
    for i in range(pos.shape[0]):
        if not moving[i]:
            continue
        theta = actions[i] * dtheta + sigma * noise[i, cursor[i]]
        cursor[i] += 1
        dx = step_len * math.cos(theta)
        dy = step_len * math.sin(theta)
        x = pos[i, 0]
        y = pos[i, 1]
        if M.move_is_free(g, segs, walls[i], x, y, dx, dy):
            pos[i, 0] = x + dx
            pos[i, 1] = y + dy
        else:
            nx, ny = native_move(h[i], hits, nrm, pq, fwords[i], radius, x, y, dx, dy)
            pos[i, 0] = nx
            pos[i, 1] = ny


@nb.njit(cache=True)
def _outcome(g: np.ndarray, pos: np.ndarray, goals: np.ndarray, moving: np.ndarray,
             steps: np.ndarray, max_steps: int, terminated: np.ndarray, truncated: np.ndarray,
             rewards: np.ndarray, state: np.ndarray) -> None:
    """Goal test, step cap, reward and grid cell of every sub-env."""
    for i in range(pos.shape[0]):
        x = pos[i, 0]
        y = pos[i, 1]
        state[i] = M.cell_of(g, x, y)
        if not moving[i]:
            continue
        steps[i] += 1
        term = goals[i, 0] <= x <= goals[i, 2] and goals[i, 1] <= y <= goals[i, 3]
        terminated[i] = term
        truncated[i] = (not term) and steps[i] >= max_steps
        rewards[i] = GOAL_REWARD if term else 0.0


BAD_ACTION, ANY_DONE, NEED_NOISE = 1, 4, 8  # flags of _step_all


@nb.njit(cache=True)
def _step_all(g: np.ndarray, segs: np.ndarray, walls: np.ndarray, goals: np.ndarray,
              pos: np.ndarray, actions: np.ndarray, moving: np.ndarray, noise: np.ndarray,
              cursor: np.ndarray, sigma: float, step_len: float, max_steps: int,
              steps: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
              rewards: np.ndarray, state: np.ndarray, h: np.ndarray, fwords: np.ndarray,
              hits: np.ndarray, nrm: np.ndarray, pq: np.ndarray) -> int:
    """One step of every sub-env in one compiled call: :func:`_moves` and
    :func:`_outcome`. Returns flags: ``BAD_ACTION`` (nothing was changed), ``ANY_DONE``
    (an episode ended), ``NEED_NOISE`` (a sub-env used its last noise draw)."""
    for i in range(actions.shape[0]):
        if actions[i] < 0 or actions[i] > 7:
            return BAD_ACTION
    flags = 0
    _moves(g, segs, walls, pos, actions, moving, noise, cursor, sigma, step_len, h, fwords, hits,
           nrm, pq)
    _outcome(g, pos, goals, moving, steps, max_steps, terminated, truncated, rewards, state)
    for i in range(pos.shape[0]):
        if terminated[i] or truncated[i]:
            flags |= ANY_DONE
        if cursor[i] >= noise.shape[1]:
            flags |= NEED_NOISE
    return flags


class DynamicPathPlanningVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` copies of :class:`~dynrl_cli.env.DynamicPathPlanningEnv`, stepped together.

    Takes the single env's arguments (checked the same way) plus ``num_envs`` (>= 1,
    any size; each sub-env has its own Pymunk space). ``reset(seed=s)`` seeds sub-env
    ``i`` with ``s + i`` (a list gives one seed each), as ``SyncVectorEnv`` does;
    ``options={"episode": e}`` sets every reset sub-env's schedule episode and
    ``options={"reset_mask": mask}`` resets only some. ``info`` holds the single env's
    keys as arrays (``change_episode``, ``wall_end_x``, ``state``, ``steps``), each with
    its ``_key`` mask (all True, one read-only array shared by the four keys).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, layout: str | Path | None = None,
                 change_start_episode: int = 1500, change_duration_episodes: int = 175,
                 change_kind: str = "extend", change_hold_episodes: int = 500,
                 heading_noise_rad: float = 0.1, max_steps: int = 20_000,
                 step_mm: float = 25.0, agent_radius_mm: float = 25.0,
                 render_mode: str | None = None) -> None:
        who = "DynamicPathPlanningVectorEnv"
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) \
                or not 1 <= num_envs <= 1_000_000:
            raise ValueError(f"{who}: num_envs must be an integer in 1..1000000, got {num_envs!r}")
        cfg = check_env_args(
            who, change_start_episode=change_start_episode,
            change_duration_episodes=change_duration_episodes, change_kind=change_kind,
            change_hold_episodes=change_hold_episodes, heading_noise_rad=heading_noise_rad,
            max_steps=max_steps, step_mm=step_mm, agent_radius_mm=agent_radius_mm)
        ch, w = cfg.change, cfg.world
        lay = load_layout(layout or DEFAULT_LAYOUT)
        validate_layout(lay, w.agent_radius_mm)
        if ch.kind == "goal" and lay.goal_after is None:
            raise ValueError(f"{who}: change_kind 'goal' needs a layout with a goal_after area")
        n = int(num_envs)
        self.num_envs = n
        self.layout = lay
        self.change_kind = KINDS[ch.kind]
        self.change_start = int(ch.start_episode)
        self.change_duration = int(ch.duration_episodes)
        self.change_hold = int(ch.hold_episodes)
        self.sigma = float(w.heading_noise_rad)
        self.max_steps = int(cfg.max_steps)
        self.step_mm = float(w.step_mm)
        self.render_mode = render_mode
        self.autoreset_mode = AutoresetMode.NEXT_STEP
        self.metadata = dict(self.metadata)

        self.single_action_space = spaces.Discrete(8)
        self.action_space = batch_space(self.single_action_space, n)
        self.single_observation_space = spaces.Box(
            low=np.zeros(2), high=np.array([lay.room.width, lay.room.height]), dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, n)

        self._g = M.geometry_array(lay, self.step_mm, w.agent_radius_mm)
        self._segs = lay.fixed_segments()
        self.physics = [ContactSpace(lay, 1, w.agent_radius_mm) for _ in range(n)]
        self._fast = NATIVE
        # what _moves needs of each space: its handles and filter word, and scratch buffers
        self._h = (np.array([p.handles for p in self.physics], dtype=np.int64) if NATIVE
                   else np.zeros((n, N_H), dtype=np.int64))
        self._fwords = np.array([p.filter_word(0) for p in self.physics], dtype=np.int64)
        p0 = self.physics[0]
        self._scratch = (p0.hits, p0.normals, p0.point_info)
        self._start = np.array(lay.start, dtype=np.float64)
        self._pos = np.tile(self._start, (n, 1))
        self._walls = np.tile(lay.changing_segment(0.0), (n, 1))
        g0 = lay.goal
        self._goals = np.tile([g0.x_min, g0.y_min, g0.x_max, g0.y_max], (n, 1)).astype(np.float64)
        self._episode = np.full(n, -1, dtype=np.int64)
        self._steps = np.zeros(n, dtype=np.int64)
        self._state = np.zeros(n, dtype=np.int64)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._noise = np.zeros((n, NOISE_BLOCK))
        self._cursor = np.full(n, NOISE_BLOCK, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._started = False
        self._any_done = False  # some sub-env's episode ended: it resets on the next step
        self._need_noise = True  # some sub-env needs new heading-noise draws
        self._all_moving = np.ones(n, dtype=np.bool_)
        self._info_mask = np.ones(n, dtype=np.bool_)
        self._info_mask.flags.writeable = False

    # -- the schedule and the reset of one sub-env --------------------------------------

    def _rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:  # never seeded: a random seed, as the single env does
            rng, self._seeds[i] = seeding.np_random()
            self._rngs[i] = rng
        return rng

    def _reset_one(self, i: int) -> None:
        e = int(self._episode[i])
        p = wall_progress(self.change_kind, e, self.change_start, self.change_duration,
                          self.change_hold)
        wall = self.layout.changing_segment(float(p))
        self._walls[i] = wall
        lay = self.layout
        gl = lay.goal_after if (goal_moved(self.change_kind, e, self.change_start)
                                and lay.goal_after is not None) else lay.goal
        self._goals[i] = (gl.x_min, gl.y_min, gl.x_max, gl.y_max)
        self.physics[i].set_changing_wall(0, wall)
        self._pos[i] = self._start
        self._steps[i] = 0
        self._state[i] = M.cell_of(self._g, self._start[0], self._start[1])

    def _infos(self) -> dict[str, Any]:
        mask = self._info_mask  # every key is set for every sub-env: one read-only mask
        return {"change_episode": self._episode.copy(), "_change_episode": mask,
                "wall_end_x": self._walls[:, 2].copy(), "_wall_end_x": mask,
                "state": self._state.copy(), "_state": mask,
                "steps": self._steps.copy(), "_steps": mask}

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(f"reset: a list of seeds needs num_envs={n} entries, got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
            raise ValueError(f"reset: options['reset_mask'] must be a bool array of shape ({n},)")
        episode = check_episode("reset", options["episode"]) if "episode" in options else None
        for i in (int(j) for j in np.flatnonzero(mask)):
            s = seeds[i]
            if s is not None:
                self._rngs[i], self._seeds[i] = seeding.np_random(s)
                self._cursor[i] = NOISE_BLOCK
                self._episode[i] = -1
            self._rng(i)
            self._episode[i] = episode if episode is not None else self._episode[i] + 1
            self._reset_one(i)
        self._terminated[mask] = False
        self._truncated[mask] = False
        self._autoreset[mask] = False
        self._any_done = bool(self._autoreset.any())
        self._need_noise = True
        self._started = True
        return self._pos.copy(), self._infos()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        acts = np.asarray(actions)
        if acts.shape != (self.num_envs,) or acts.dtype.kind not in "iu":
            raise ValueError(f"actions must be {self.num_envs} ints in 0..7, got {actions!r}")
        acts = acts.astype(np.int64, copy=False)
        any_reset = self._any_done
        if any_reset:
            resetting = self._autoreset.copy()
            moving = ~resetting
            for i in np.flatnonzero(resetting):
                self._episode[i] += 1
                self._reset_one(int(i))
            self._rewards[resetting] = 0.0
            self._terminated[resetting] = False
            self._truncated[resetting] = False
        else:
            moving = self._all_moving
        if self._need_noise:
            for i in np.flatnonzero(moving & (self._cursor >= NOISE_BLOCK)):
                self._noise[i] = self._rng(int(i)).standard_normal(NOISE_BLOCK)
                self._cursor[i] = 0
        if self._fast:
            flags = _step_all(self._g, self._segs, self._walls, self._goals, self._pos, acts,
                              moving, self._noise, self._cursor, self.sigma, self.step_mm,
                              self.max_steps, self._steps, self._terminated, self._truncated,
                              self._rewards, self._state, self._h, self._fwords, *self._scratch)
            if flags & BAD_ACTION:
                raise ValueError(f"actions must be {self.num_envs} ints in 0..7, got {actions!r}")
        else:  # pragma: no cover - platforms without the compiled calls: Pymunk's Python API
            if acts.min() < 0 or acts.max() > 7:
                raise ValueError(f"actions must be {self.num_envs} ints in 0..7, got {actions!r}")
            for i in np.flatnonzero(moving):
                theta = acts[i] * (math.pi / 4) + self.sigma * self._noise[i, self._cursor[i]]
                self._cursor[i] += 1
                x, y = float(self._pos[i, 0]), float(self._pos[i, 1])
                self._pos[i] = self.physics[i].move(0, x, y, self.step_mm * math.cos(theta),
                                                    self.step_mm * math.sin(theta))
            _outcome(self._g, self._pos, self._goals, moving, self._steps, self.max_steps,
                     self._terminated, self._truncated, self._rewards, self._state)
            flags = ANY_DONE | NEED_NOISE  # check both next time
        self._any_done = bool(flags & ANY_DONE)
        self._need_noise = bool(flags & NEED_NOISE)
        if self._any_done or any_reset:
            np.logical_or(self._terminated, self._truncated, out=self._autoreset)
        return (self._pos.copy(), self._rewards.copy(), self._terminated.copy(),
                self._truncated.copy(), self._infos())

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """The seed of each sub-env's generator (``None`` before the first reset)."""
        return tuple(self._seeds)

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode != "rgb_array":
            return None
        from dynrl_cli.world.render import render_rgb

        r = self.physics[0].radius
        return tuple(render_rgb(self.layout, self._walls[i], self._pos[i], r)
                     for i in range(self.num_envs))

"""The lockstep batch engine: up to 31 runs share one Pymunk space and one compiled kernel.

:class:`Engine` keeps a queue of :class:`RunSpec` and a set of slots. Each round the
kernel advances every slot until it needs Pymunk; then one batched Pymunk call resolves
the contacts of all waiting slots at once. A slot whose run has finished is refilled
from the queue, so batches stay full until the queue is empty.

Every run draws its random numbers from its own streams, seeded by
``SeedSequence(seed)`` (one child stream for action selection, one for heading noise,
a third for the planning of Dyna and of the planning reactions),
in fixed blocks; nothing a run computes depends on which other runs share its batch.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

from dynrl_cli.agents import reactions as R
from dynrl_cli.agents.detector import FEED_LATEST, FEED_MEAN, N_DF, N_DI, SIGNAL_EMA, SIGNAL_SMA
from dynrl_cli.agents.rivals import ADWIN_ROWS, MAX_BUCKETS, N_AD, N_PH, PH_BOTH, PH_DOWN, PH_UP
from dynrl_cli.experiment import kernel as K
from dynrl_cli.world.closure import closure_episode
from dynrl_cli.world.groundtruth import affected_states
from dynrl_cli.world.layout import Layout
from dynrl_cli.world.physics import DEFAULT_SUBSTEPS, MAX_SLOTS, BatchPhysics
from dynrl_cli.world.schedule import KIND_GOAL, KIND_NONE, KINDS

RNG_BLOCK = 4096
PLAN_BLOCK_STEPS = 1024  # agent steps per block of the planning stream
NATIVE_ROUNDS = 2000  # Pymunk rounds per compiled call, between progress reports
MAX_EVENTS = 32768  # detection events logged per run (episode, state); counts stay exact beyond
N_ACTIONS = 8


@dataclass(frozen=True)
class WorldSpec:
    """What all runs of one engine share: the room and the agent's body."""

    layout: Layout
    step_mm: float = 25.0
    radius_mm: float = 25.0
    substeps: int = DEFAULT_SUBSTEPS
    collision_slop_mm: float = 0.01


@dataclass(frozen=True)
class RunSpec:
    """Everything that makes one run, besides its world. ``key`` identifies it."""

    key: str
    seed: int
    episodes: int = 5000
    max_steps: int = 20_000
    method: str = "PD"
    planning_steps: int = 5
    kappa: float = 0.001
    goal_target: str = "reward"
    alpha: float = 0.1
    tau: float = 0.1
    gamma: float = 0.9
    q_init: float = 5.0
    theta_t: int = 5
    theta_m: float = 0.01
    ema_short: int = 12
    ema_long: int = 26
    signal: int = 9
    signal_kind: str = "sma"
    feed: str = "latest"
    reset_history: bool = False
    change_kind: str = "extend"
    change_start: int = 1500
    change_duration: int = 175
    change_hold: int = 500
    detector_kind: str = "macd"
    sample: str = "greedy"
    reset_target: str = "state"
    period: int = 500
    ph_min_instances: int = 30
    ph_delta: float = 0.005
    ph_threshold: float = 1.0
    ph_alpha: float = 1 - 0.0001
    ph_mode: str = "up"
    adwin_delta: float = 0.002
    adwin_clock: int = 32
    adwin_min_window: int = 5
    adwin_grace: int = 10
    adwin_direction: str = "up"
    oracle_at: str = "start"
    entropy: str = "normalised"
    react_reset: str = "mean"
    react_scope: str = "state"
    react_radius: int = 1
    react_boost_tau: float = 0.0
    react_bonus_kappa: float = 0.0
    react_duration: int = 20
    react_unit: str = "visits"
    react_replan_steps: int = 0
    react_replan_theta: float = 1e-4
    react_plan_steps: int = 0
    react_plan_episodes: int = 100
    heading_noise_rad: float = 0.1
    reward: float = 10.0
    snapshot_episodes: tuple[int, ...] = ()


@dataclass
class RunResult:
    """Per-episode records of one finished run, plus its snapshots."""

    spec: RunSpec
    steps: np.ndarray  # (E,) int64
    detections: np.ndarray  # (E,) int64
    truncated: np.ndarray  # (E,) bool
    wall_end_x: np.ndarray  # (E,) float64
    entropy: np.ndarray  # (E,) float64, mean policy entropy of the visited states
    snapshot_episodes: tuple[int, ...] = ()
    snapshot_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (K, S, A)
    snapshot_detections: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (K, S)
    events: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int32))  # (n, 2)
    events_dropped: int = 0
    wall_time_s: float = 0.0
    computed_as: str = ""  # the key of the run that computed these records, if another


def geometry_array(world: WorldSpec) -> np.ndarray:
    """The kernel's shared geometry (``kernel.G_*`` columns) of a world."""
    lay = world.layout
    g = np.zeros(K.N_G)
    g[K.G_W], g[K.G_H] = lay.room.width, lay.room.height
    g[K.G_NX], g[K.G_NY] = lay.grid.nx, lay.grid.ny
    gl = lay.goal
    g[K.G_GX0], g[K.G_GY0], g[K.G_GX1], g[K.G_GY1] = gl.x_min, gl.y_min, gl.x_max, gl.y_max
    g[K.G_SX], g[K.G_SY] = lay.start
    g[K.G_STEP], g[K.G_RADIUS], g[K.G_SUBSTEPS] = world.step_mm, world.radius_mm, world.substeps
    ga = lay.goal_after or gl
    g[K.G_AX0], g[K.G_AY0], g[K.G_AX1], g[K.G_AY1] = ga.x_min, ga.y_min, ga.x_max, ga.y_max
    cw = lay.changing_wall
    g[K.G_CFX], g[K.G_CFY] = cw.fixed_end
    g[K.G_C0X], g[K.G_C0Y] = cw.free_end
    g[K.G_C1X], g[K.G_C1Y] = cw.final_free_end
    g[K.G_MARGIN] = 1e-6
    return g


def run_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The two random streams of a run: action selection, heading noise."""
    a, b = np.random.SeedSequence(seed).spawn(2)
    return np.random.Generator(np.random.PCG64(a)), np.random.Generator(np.random.PCG64(b))


def planning_stream(seed: int) -> np.random.Generator:
    """The run's third stream, for Dyna's planning draws: the third child of
    ``SeedSequence(seed)`` (the first two are :func:`run_streams`, unchanged by it)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(2,))))


def planning_block(spec: RunSpec) -> int:
    """Uniforms per block of a run's planning stream (0 without planning): enough for
    PLAN_BLOCK_STEPS agent steps, one uniform per planning update."""
    if spec.method in R.METHOD_MODELS:
        return spec.planning_steps * PLAN_BLOCK_STEPS
    return spec.react_plan_steps * PLAN_BLOCK_STEPS if spec.method == "PD" else 0


def reaction_flags(spec: RunSpec) -> int:
    """The kernel's ``RX_ON`` flags of a run (0: the paper's PD, or QL)."""
    on = 0
    if spec.method == "PD":
        if (spec.react_reset != "mean" or spec.react_scope != "state"
                or spec.react_boost_tau > 0 or spec.react_bonus_kappa > 0
                or spec.react_replan_steps > 0 or spec.react_plan_steps > 0):
            on |= R.ON_REACT
        if (spec.react_boost_tau > 0 or spec.react_bonus_kappa > 0) and spec.react_duration > 0:
            on |= R.ON_SELECT
            if spec.react_unit == "episodes":
                on |= R.ON_EPDECAY
        if spec.react_bonus_kappa > 0:
            on |= R.ON_TRACK
        if spec.react_replan_steps > 0:
            on |= R.ON_MODEL
        if spec.react_plan_steps > 0:
            on |= R.ON_MODEL | R.ON_PLAN
    elif spec.method in R.METHOD_MODELS:
        on |= R.ON_MODEL
        if spec.method == "DynaQPlus":
            on |= R.ON_TRACK
        if spec.planning_steps > 0:
            on |= R.ON_PLAN
    return on


class Engine:
    """Runs many :class:`RunSpec` in one world, ``n_slots`` at a time.

    Example:
        >>> eng = Engine(WorldSpec(layout), n_slots=31)          # doctest: +SKIP
        >>> for res in eng.run(specs): ...                        # doctest: +SKIP
    """

    def __init__(self, world: WorldSpec, n_slots: int = MAX_SLOTS, max_episodes: int = 1,
                 max_snapshots: int = 0) -> None:
        if not 1 <= n_slots <= MAX_SLOTS:
            raise ValueError(f"n_slots must be in 1..{MAX_SLOTS}")
        self.world = world
        lay = world.layout
        self.n_slots = B = n_slots
        S = lay.n_states
        A = N_ACTIONS
        self.physics = BatchPhysics(lay, B, world.radius_mm, world.substeps,
                                    world.collision_slop_mm)
        self.g = geometry_array(world)
        self.segs = lay.fixed_segments()
        self.si = np.zeros((B, K.N_SI), dtype=np.int64)
        self.si[:, K.SI_STATUS] = K.EMPTY
        self.sf = np.zeros((B, K.N_SF))
        self.pi = np.zeros((B, K.N_PI), dtype=np.int64)
        self.pf = np.zeros((B, K.N_PF))
        self.Q = np.zeros((B, S, A))
        self.dfl = np.zeros((B, S, max(N_DF, N_PH)))
        self.dint = np.zeros((B, S, N_DI), dtype=np.int64)
        self.ring = np.zeros((B, S, 64))
        self.det_count = np.zeros((B, S), dtype=np.int64)
        self.vis_flag = np.zeros((B, S), dtype=np.int8)
        self.vis_list = np.zeros((B, S), dtype=np.int64)
        self.affected = np.zeros((B, S), dtype=np.int8)
        self.events = np.zeros((B, MAX_EVENTS, 2), dtype=np.int32)
        self.pol = np.zeros((B, S, A + 3))  # policy cache (kernel.POL_*)
        self.pol_ok = np.zeros((B, S), dtype=np.int8)
        # reactions and the tabular model (dynrl_cli.agents.reactions)
        self.rxi = np.zeros((B, R.N_RXI), dtype=np.int64)
        self.rxf = np.zeros((B, R.N_RXF))
        self.rcnt = np.zeros((B, S), dtype=np.int64)
        self.last = np.zeros((B, S, A), dtype=np.int64)
        self.m_s2 = np.full((B, S, A), R.UNSEEN, dtype=np.int64)
        self.m_r = np.zeros((B, S, A))
        self.obs = np.zeros((B, S * A), dtype=np.int64)
        self.prio = np.zeros((B, S * A))
        self.punif = np.zeros((B, 1))
        self._plan_rngs: list[np.random.Generator | None] = [None] * B
        self._affected_cache: dict[str, np.ndarray] = {}
        self._alloc_adwin(1)
        self.unif = np.zeros((B, RNG_BLOCK))
        self.norm = np.zeros((B, RNG_BLOCK))
        self._alloc_records(max_episodes, max_snapshots)
        self._rngs: list[tuple[np.random.Generator, np.random.Generator] | None] = [None] * B
        self._specs: list[RunSpec | None] = [None] * B
        self._t0 = [0.0] * B
        #: run the Pymunk rounds from the compiled loop (False: from Python, as a check)
        self.native = True
        self.native_rounds = NATIVE_ROUNDS

    def _alloc_adwin(self, n_states: int) -> None:
        """ADWIN's bucket rows are large (ROWS x 6 per state); only allocated when a run
        uses ADWIN."""
        B = self.n_slots
        self.ad_sc = np.zeros((B, n_states, N_AD))
        self.ad_tot = np.zeros((B, n_states, ADWIN_ROWS, MAX_BUCKETS + 1))
        self.ad_var = np.zeros((B, n_states, ADWIN_ROWS, MAX_BUCKETS + 1))
        self.ad_cur = np.zeros((B, n_states, ADWIN_ROWS), dtype=np.int64)

    def _state(self) -> tuple[np.ndarray, ...]:
        st = tuple(getattr(self, n) for n in K.STATE_FIELDS)
        return st

    def affected_mask(self, change_kind: str) -> np.ndarray:
        """The states the change affects (ground truth for the oracle), cached per kind."""
        if change_kind not in self._affected_cache:
            lay, w = self.world.layout, self.world
            kind = KINDS[change_kind]
            if kind == KIND_NONE:
                m = np.zeros(lay.n_states, dtype=bool)
            elif kind == KIND_GOAL:
                m = affected_states(lay, w.radius_mm, w.step_mm, 0.0, 0.0, lay.goal_after)
            else:
                m = affected_states(lay, w.radius_mm, w.step_mm, 0.0, 1.0)
            self._affected_cache[change_kind] = m
        return self._affected_cache[change_kind]

    def oracle_episode(self, spec: RunSpec) -> int:
        """The episode the ``oracle`` resets in (-1: never): t_ES, t_EE (gradual kinds) or
        the closure episode (:mod:`dynrl_cli.world.closure`), by ``spec.oracle_at``."""
        if spec.oracle_at == "closure":
            if spec.detector_kind != "oracle" or spec.method != "PD":
                return -1  # computing the closure costs seconds: only for oracle runs
            ep = closure_episode(self.world.layout, spec.change_kind, spec.change_start,
                                 spec.change_duration, self.world.radius_mm)
            return -1 if ep is None else ep
        gradual = spec.change_kind in ("extend", "retract")
        return spec.change_start + (spec.change_duration if spec.oracle_at == "end" and gradual
                                    else 0)

    def _alloc_records(self, max_episodes: int, max_snapshots: int) -> None:
        B, S, A = self.Q.shape
        self.rec_i = np.zeros((B, max_episodes, K.N_RI), dtype=np.int64)
        self.rec_f = np.zeros((B, max_episodes, K.N_RF))
        self.snap_eps = np.full((B, max(1, max_snapshots)), -1, dtype=np.int64)
        self.snap_q = np.zeros((B, max(1, max_snapshots), S, A))
        self.snap_det = np.zeros((B, max(1, max_snapshots), S), dtype=np.int64)

    def _load(self, b: int, spec: RunSpec) -> None:
        si, sf, pi, pf = self.si, self.sf, self.pi, self.pf
        si[b] = 0
        si[b, K.SI_N_EPISODES] = spec.episodes
        si[b, K.SI_MAX_STEPS] = spec.max_steps
        si[b, K.SI_STATUS] = K.RUNNING
        sf[b] = 0.0
        sf[b, K.SF_X], sf[b, K.SF_Y] = self.world.layout.start
        sf[b, K.SF_W0:K.SF_W3 + 1] = np.nan
        pf[b, K.PF_ALPHA], pf[b, K.PF_TAU], pf[b, K.PF_GAMMA] = spec.alpha, spec.tau, spec.gamma
        pf[b, K.PF_QINIT], pf[b, K.PF_THETA_M] = spec.q_init, spec.theta_m
        pf[b, K.PF_KS] = 2.0 / (spec.ema_short + 1.0)
        pf[b, K.PF_KL] = 2.0 / (spec.ema_long + 1.0)
        pf[b, K.PF_SIGMA], pf[b, K.PF_REWARD] = spec.heading_noise_rad, spec.reward
        pi[b, K.PI_DET_KIND] = K.DET_KINDS[spec.detector_kind] if spec.method == "PD" else K.DET_NONE
        pi[b, K.PI_THETA_T], pi[b, K.PI_SIGLEN] = spec.theta_t, spec.signal
        pi[b, K.PI_SIGKIND] = SIGNAL_SMA if spec.signal_kind == "sma" else SIGNAL_EMA
        pi[b, K.PI_FEED] = FEED_LATEST if spec.feed == "latest" else FEED_MEAN
        pi[b, K.PI_RESET] = int(spec.reset_history)
        pi[b, K.PI_CHANGE_KIND] = KINDS[spec.change_kind]
        pi[b, K.PI_CHANGE_START], pi[b, K.PI_CHANGE_DUR] = spec.change_start, spec.change_duration
        pi[b, K.PI_CHANGE_HOLD] = spec.change_hold
        pi[b, K.PI_SAMPLE] = K.SAMPLE_ALL if spec.sample == "all" else K.SAMPLE_GREEDY
        pi[b, K.PI_RESET_TARGET] = (K.TARGET_INCOMING if spec.reset_target == "state_and_incoming"
                                    else K.TARGET_STATE)
        pi[b, K.PI_PERIOD] = spec.period
        pi[b, K.PI_PH_MIN] = spec.ph_min_instances
        pi[b, K.PI_PH_MODE] = {"up": PH_UP, "down": PH_DOWN, "both": PH_BOTH}[spec.ph_mode]
        pf[b, K.PF_PH_DELTA], pf[b, K.PF_PH_THRESH] = spec.ph_delta, spec.ph_threshold
        pf[b, K.PF_PH_ALPHA], pf[b, K.PF_AD_DELTA] = spec.ph_alpha, spec.adwin_delta
        pi[b, K.PI_AD_CLOCK], pi[b, K.PI_AD_MINLEN] = spec.adwin_clock, spec.adwin_min_window
        pi[b, K.PI_AD_GRACE] = spec.adwin_grace
        pi[b, K.PI_AD_BOTH] = int(spec.adwin_direction == "both")
        pi[b, K.PI_ORACLE_EP] = self.oracle_episode(spec)
        self.Q[b] = spec.q_init
        self.pol_ok[b] = 0
        self._load_reaction(b, spec)
        self.dfl[b] = 0.0
        self.dint[b] = 0
        self.ring[b] = 0.0
        self.det_count[b] = 0
        self.vis_flag[b] = 0
        self.affected[b] = self.affected_mask(spec.change_kind) if spec.detector_kind == "oracle" else 0
        if spec.method == "PD" and spec.detector_kind == "adwin" and self.ad_sc.shape[1] == 1:
            self._alloc_adwin(self.Q.shape[1])
        self.ad_sc[b] = 0.0  # ADWIN re-initialises a zeroed state on first use
        n_snap = len(spec.snapshot_episodes)
        if self.rec_i.shape[1] < spec.episodes or self.snap_eps.shape[1] < n_snap:
            raise ValueError("engine records too small for this run")
        self.rec_i[b] = 0
        self.rec_f[b] = 0.0
        self.snap_eps[b] = -1
        self.snap_eps[b, : len(spec.snapshot_episodes)] = sorted(spec.snapshot_episodes)
        K.begin_episode(self.g, self._state(), b)
        self.physics.reset_slot(b, self.world.layout.start)
        self._rngs[b] = run_streams(spec.seed)
        self._refill(b)
        self._specs[b] = spec
        self._t0[b] = time.perf_counter()

    def _load_reaction(self, b: int, spec: RunSpec) -> None:
        """The reaction's settings and an empty model, bonus clock and queue for slot b."""
        rxi, rxf = self.rxi, self.rxf
        rxi[b] = 0
        rxf[b] = 0.0
        on = reaction_flags(spec)
        rxi[b, R.RX_ON] = on
        rxi[b, R.RX_RESET] = R.RESETS[spec.react_reset]
        rxi[b, R.RX_SCOPE] = R.SCOPES[spec.react_scope]
        rxi[b, R.RX_RADIUS] = spec.react_radius
        rxi[b, R.RX_DUR] = spec.react_duration
        rxi[b, R.RX_UNIT] = R.UNIT_EPISODES if spec.react_unit == "episodes" else R.UNIT_VISITS
        rxi[b, R.RX_TARGET] = int(spec.reset_target == "state_and_incoming")
        rxi[b, R.RX_REPLAN] = spec.react_replan_steps if spec.method == "PD" else 0
        rxi[b, R.RX_MODEL] = R.METHOD_MODELS.get(spec.method, R.MODEL_NONE)
        rxi[b, R.RX_PLAN_N] = spec.planning_steps if on & R.ON_PLAN else 0
        if spec.method == "PD" and on & R.ON_PLAN:  # Dyna-Q planning, opened by a detection
            rxi[b, R.RX_MODEL] = R.MODEL_DYNA_Q
            rxi[b, R.RX_PLAN_N] = spec.react_plan_steps
            rxi[b, R.RX_PLAN_WIN] = spec.react_plan_episodes
        rxi[b, R.RX_GOALBOOT] = int(spec.goal_target == "bootstrap")
        rxf[b, R.RXF_BOOST_TAU] = spec.react_boost_tau
        rxf[b, R.RXF_BONUS] = spec.react_bonus_kappa
        rxf[b, R.RXF_KAPPA] = spec.kappa
        rxf[b, R.RXF_THETA] = spec.react_replan_theta
        rxf[b, R.RXF_HSCALE] = R.ENTROPY_SCALES[spec.entropy] if spec.method == "PD" else 1.0
        rxf[b, R.RXF_QINIT] = spec.q_init
        self.rcnt[b] = 0
        self.last[b] = 0
        self.m_s2[b] = R.UNSEEN
        self.m_r[b] = 0.0
        self.prio[b] = 0.0
        n = planning_block(spec) if on & R.ON_PLAN else 0
        if n > self.punif.shape[1]:
            old = self.punif
            self.punif = np.zeros((self.n_slots, n))
            self.punif[:, : old.shape[1]] = old
        rxi[b, R.RX_PLEN] = n
        self._plan_rngs[b] = planning_stream(spec.seed) if n > 0 else None

    def _refill(self, b: int, spent_only: bool = False) -> None:
        """Fresh blocks of slot b's random streams; with ``spent_only``, only of the
        streams whose block cannot serve the next step."""
        rngs = self._rngs[b]
        assert rngs is not None
        if not spent_only or self.si[b, K.SI_CURSOR] >= RNG_BLOCK:
            self.unif[b] = rngs[0].random(RNG_BLOCK)
            self.norm[b] = rngs[1].standard_normal(RNG_BLOCK)
            self.si[b, K.SI_CURSOR] = 0
        prng = self._plan_rngs[b]
        n = int(self.rxi[b, R.RX_PLEN])
        if prng is not None and (not spent_only or self.rxi[b, R.RX_PCUR]
                                 + self.rxi[b, R.RX_PLAN_N] > n):
            self.punif[b, :n] = prng.random(n)
            self.rxi[b, R.RX_PCUR] = 0

    def _harvest(self, b: int) -> RunResult:
        spec = self._specs[b]
        assert spec is not None
        E = spec.episodes
        n_snap = len(spec.snapshot_episodes)
        n_ev = int(self.si[b, K.SI_NEV])
        res = RunResult(
            spec=spec,
            steps=self.rec_i[b, :E, K.RI_STEPS].copy(),
            detections=self.rec_i[b, :E, K.RI_DET].copy(),
            truncated=self.rec_i[b, :E, K.RI_TRUNC].astype(bool),
            wall_end_x=self.rec_f[b, :E, K.RF_WALL].copy(),
            entropy=self.rec_f[b, :E, K.RF_ENTROPY].copy(),
            snapshot_episodes=tuple(sorted(spec.snapshot_episodes)),
            snapshot_q=self.snap_q[b, :n_snap].copy(),
            snapshot_detections=self.snap_det[b, :n_snap].copy(),
            events=self.events[b, : min(n_ev, MAX_EVENTS)].copy(),
            events_dropped=max(0, n_ev - MAX_EVENTS),
            wall_time_s=time.perf_counter() - self._t0[b],
        )
        self._specs[b] = None
        self.si[b, K.SI_STATUS] = K.EMPTY
        self.physics.reset_slot(b, self.physics.park_position(b))
        return res

    def run(self, specs: Iterable[RunSpec],
            on_progress: Callable[[int, int, int], None] | None = None,
            progress_every_s: float = 0.2) -> Iterator[RunResult]:
        """Run every spec; yield each :class:`RunResult` as soon as its run finishes.

        ``on_progress(steps, episodes, runs)`` is called about every ``progress_every_s``
        seconds with the agent steps, episodes and runs finished since the last call.
        """
        queue = deque(specs)
        need_e = max((s.episodes for s in queue), default=1)
        need_k = max((len(s.snapshot_episodes) for s in queue), default=0)
        if need_e > self.rec_i.shape[1] or need_k > self.snap_eps.shape[1]:
            self._alloc_records(max(need_e, self.rec_i.shape[1]),
                                max(need_k, self.snap_eps.shape[1]))
        si, sf = self.si, self.sf
        B = self.n_slots
        for b in range(B):
            if queue and si[b, K.SI_STATUS] == K.EMPTY:
                self._load(b, queue.popleft())
        phys = self.physics
        advance = K.advance
        park = np.array([phys.park_position(b) for b in range(B)])
        status = si[:, K.SI_STATUS]
        rows, pv = phys.rows, phys.pv
        got = np.zeros((pv.shape[0], 2))
        has_got = False
        pending_steps = 0
        done_since = 0
        eps_harvested = 0
        eps_reported = 0
        last = time.perf_counter()

        def report() -> None:
            nonlocal pending_steps, done_since, eps_reported, last
            assert on_progress is not None
            active = (status != K.EMPTY)
            eps_now = eps_harvested + int(si[active, K.SI_EPISODE].sum())
            on_progress(pending_steps, eps_now - eps_reported, done_since)
            eps_reported = eps_now
            pending_steps = 0
            done_since = 0
            last = time.perf_counter()

        native = self.native and phys.fast
        step_first = False
        while True:
            if native:
                h, n_pv, n_v, n_p, got = phys.native()
                taken, flags, has_got = K.run_rounds(
                    self.g, self.segs, self._state(), self.unif, self.norm, got, rows, pv,
                    park, has_got, step_first, h, n_pv, n_v, n_p, self.native_rounds)
                step_first = False
                if flags & K.F_MOVED:
                    raise RuntimeError("Pymunk moved its output buffer; cannot continue")
            else:
                taken, flags = advance(self.g, self.segs, self._state(), self.unif, self.norm,
                                       got, rows, pv, park, has_got)
                has_got = False
            pending_steps += int(taken)
            if on_progress is not None and time.perf_counter() - last >= progress_every_s:
                report()
            if flags & K.F_NEED_RNG:
                for slot in np.flatnonzero(status == K.NEED_RNG).tolist():
                    self._refill(slot, spent_only=True)
                    si[slot, K.SI_STATUS] = K.RUNNING
                continue
            if flags & K.F_DONE:
                for slot in np.flatnonzero(status == K.DONE).tolist():
                    res = self._harvest(slot)
                    eps_harvested += len(res.steps)
                    done_since += 1
                    yield res
                    if queue:
                        self._load(slot, queue.popleft())
                rows, pv = phys.rows, phys.pv  # bodies were replaced: new native order
                continue
            if has_got:  # the compiled loop used up its rounds; its last results wait
                continue
            if not flags & K.F_WAIT:
                break
            if flags & K.F_DIRTY:
                dirty = si[:, K.SI_WALL_DIRTY]
                for slot in np.flatnonzero(dirty).tolist():
                    phys.set_changing_wall(slot, sf[slot, K.SF_W0:K.SF_W3 + 1])
                dirty[:] = 0
            if native:
                step_first = True
            else:
                got = phys.step_rows()
                has_got = True
        if on_progress is not None:
            report()

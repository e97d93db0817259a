"""The batch engine: up to 31 runs share one Pymunk space of walls and one compiled kernel.

:class:`Engine` keeps a queue of :class:`RunSpec` and a set of slots. The kernel advances
every slot until it needs fresh random numbers or has finished its run; its moves query
the space from compiled code. A slot whose run has finished is refilled from the queue,
so batches stay full until the queue is empty.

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
from dynrl_cli.agents.detector import N_DF, N_DI
from dynrl_cli.agents.rivals import ADWIN_ROWS, MAX_BUCKETS, N_AD, N_PH
from dynrl_cli.experiment import kernel as K
from dynrl_cli.experiment.spec import (
    RunSpec,
    oracle_episode,
    pack_params,
    pack_reaction,
    planning_block,
    reaction_flags,
)
from dynrl_cli.world.groundtruth import affected_by_change
from dynrl_cli.world.layout import Layout
from dynrl_cli.world.motion import geometry_array
from dynrl_cli.world.physics import MAX_SLOTS, ContactSpace

RNG_BLOCK = 4096
MAX_EVENTS = 32768  # detection events logged per run (episode, state); counts stay exact beyond
N_ACTIONS = 8


@dataclass(frozen=True)
class WorldSpec:
    """What all runs of one engine share: the room and the agent's body."""

    layout: Layout
    step_mm: float = 25.0
    radius_mm: float = 25.0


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


def run_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The two random streams of a run: action selection, heading noise."""
    a, b = np.random.SeedSequence(seed).spawn(2)
    return np.random.Generator(np.random.PCG64(a)), np.random.Generator(np.random.PCG64(b))


def planning_stream(seed: int) -> np.random.Generator:
    """The run's third stream, for Dyna's planning draws: the third child of
    ``SeedSequence(seed)`` (the first two are :func:`run_streams`, unchanged by it)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(2,))))


def needs_full(specs: Iterable[RunSpec]) -> bool:
    """Whether any of ``specs`` needs the full kernel (:data:`kernel.Full`): Page-Hinkley,
    ADWIN or a reaction (with its model and planning). Every other run, the paper's QL and
    PD among them, runs in the lean kernel, which compiles about a third faster."""
    return any(s.detector_name in ("page_hinkley", "adwin") or reaction_flags(s) for s in specs)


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
        self.physics = ContactSpace(lay, B, world.radius_mm)
        self._full: np.ndarray | None = None  # the kernel's ``full`` argument (K.Full)
        self.g = geometry_array(lay, world.step_mm, world.radius_mm)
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
        self._alloc_adwin(1)
        self.unif = np.zeros((B, RNG_BLOCK))
        self.norm = np.zeros((B, RNG_BLOCK))
        self._alloc_records(max_episodes, max_snapshots)
        self._rngs: list[tuple[np.random.Generator, np.random.Generator] | None] = [None] * B
        self._specs: list[RunSpec | None] = [None] * B
        self._t0 = [0.0] * B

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
        """The states the change affects (ground truth for the oracle, cached)."""
        w = self.world
        return affected_by_change(w.layout, change_kind, w.radius_mm, w.step_mm)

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
        w = self.world
        pack_params(spec, oracle_episode(spec, w.layout, w.radius_mm), pi[b], pf[b])
        self.Q[b] = spec.agent.q_init
        self.pol_ok[b] = 0
        self._load_reaction(b, spec)
        self.dfl[b] = 0.0
        self.dint[b] = 0
        self.ring[b] = 0.0
        self.det_count[b] = 0
        self.vis_flag[b] = 0
        oracle = spec.detector.kind == "oracle"
        self.affected[b] = self.affected_mask(spec.change.kind) if oracle else 0
        if spec.detector_name == "adwin" and self.ad_sc.shape[1] == 1:
            self._alloc_adwin(self.Q.shape[1])
        self.ad_sc[b] = 0.0  # ADWIN re-initialises a zeroed state on first use
        n_snap = len(spec.snapshot_episodes)
        if self.rec_i.shape[1] < spec.episodes or self.snap_eps.shape[1] < n_snap:
            raise ValueError("engine records too small for this run")
        self.rec_i[b] = 0
        self.rec_f[b] = 0.0
        self.snap_eps[b] = -1
        self.snap_eps[b, : len(spec.snapshot_episodes)] = sorted(spec.snapshot_episodes)
        if self._full is None and needs_full([spec]):
            raise RuntimeError("internal error: a run that needs the full kernel in a lean batch")
        K.begin_episode(self.g, self._state(), b, self._full)
        self._rngs[b] = run_streams(spec.seed)
        self._refill(b)
        self._specs[b] = spec
        self._t0[b] = time.perf_counter()

    def _load_reaction(self, b: int, spec: RunSpec) -> None:
        """The reaction's settings and an empty model, bonus clock and queue for slot b."""
        on = pack_reaction(spec, self.rxi[b], self.rxf[b])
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
        self.rxi[b, R.RX_PLEN] = n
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
        return res

    def run(self, specs: Iterable[RunSpec],
            on_progress: Callable[[int, int, int], None] | None = None,
            progress_every_s: float = 0.2) -> Iterator[RunResult]:
        """Run every spec; yield each :class:`RunResult` as soon as its run finishes.

        ``on_progress(steps, episodes, runs)`` is called about every ``progress_every_s``
        seconds with the agent steps, episodes and runs finished since the last call.
        """
        queue = deque(specs)
        self._full = np.ones(1) if needs_full(queue) else None
        need_e = max((s.episodes for s in queue), default=1)
        need_k = max((len(s.snapshot_episodes) for s in queue), default=0)
        if need_e > self.rec_i.shape[1] or need_k > self.snap_eps.shape[1]:
            self._alloc_records(max(need_e, self.rec_i.shape[1]),
                                max(need_k, self.snap_eps.shape[1]))
        si = self.si
        B = self.n_slots
        for b in range(B):
            if queue and si[b, K.SI_STATUS] == K.EMPTY:
                self._load(b, queue.popleft())
        phys = self.physics
        h, walls, fwords = phys.handles, phys.wall_shapes, phys.filter_words
        hits, nrm, pq = phys.hits, phys.normals, phys.point_info
        status = si[:, K.SI_STATUS]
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

        while True:
            taken, flags = K.advance(self.g, self.segs, self._state(), self.unif, self.norm, h,
                                     hits, nrm, pq, walls, fwords, self._full)
            pending_steps += int(taken)
            if on_progress is not None and time.perf_counter() - last >= progress_every_s:
                report()
            if not flags:
                break
            # both in one pass: a finished run is harvested (and its slot refilled) at
            # once, not after every other slot has finished too
            if flags & K.F_NEED_RNG:
                for slot in np.flatnonzero(status == K.NEED_RNG).tolist():
                    self._refill(slot, spent_only=True)
                    si[slot, K.SI_STATUS] = K.RUNNING
            if flags & K.F_DONE:
                for slot in np.flatnonzero(status == K.DONE).tolist():
                    res = self._harvest(slot)
                    eps_harvested += len(res.steps)
                    done_since += 1
                    yield res
                    if queue:
                        self._load(slot, queue.popleft())
        if on_progress is not None:
            report()

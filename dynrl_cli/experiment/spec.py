"""One run's parameters: the config schema's sections, and their packing for the kernel.

A :class:`RunSpec` is a validated :class:`~dynrl_cli.config.RunConfig` (its ``agent``,
``detector``, ``reaction``, ``change`` and ``world`` sections, as a config file nests
them), one seed, a key, and the episodes to snapshot. Defaults, ranges and names are
the schema's: nothing here types a parameter again. What a run *computes* is
:func:`identity`: the config without what its method does not read (:data:`READ_BY`),
with each unread part at the schema's default.

:func:`pack_params` and :func:`pack_reaction` are the one place the parameters become
the kernel's integer and float columns (``kernel.PI_*``, ``kernel.PF_*``,
``reactions.RX_*``, ``reactions.RXF_*``).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynrl_cli.agents import reactions as R
from dynrl_cli.agents.detector import FEED_LATEST, FEED_MEAN, SIGNAL_EMA, SIGNAL_SMA
from dynrl_cli.agents.rivals import PH_BOTH, PH_DOWN, PH_UP
from dynrl_cli.config import (
    AgentConfig,
    ChangeConfig,
    DetectorConfig,
    ReactionConfig,
    RunConfig,
    WorldConfig,
    set_dotted,
)
from dynrl_cli.experiment import kernel as K
from dynrl_cli.world.closure import closure_episode
from dynrl_cli.world.layout import GOAL_REWARD, Layout
from dynrl_cli.world.schedule import KINDS

PLAN_BLOCK_STEPS = 1024  # agent steps per block of the planning stream

#: The parts of a config that only some methods read (dotted config paths): the detector
#: and the reaction only method PD, planning only Dyna-Q and Dyna-Q+, the bonus only
#: Dyna-Q+. Every other setting is read by every method.
READ_BY: dict[str, tuple[str, ...]] = {
    "detector": ("PD",),
    "reaction": ("PD",),
    "agent.planning_steps": ("DynaQ", "DynaQPlus"),
    "agent.kappa": ("DynaQPlus",),
}

_DEFAULTS: dict[str, Any] = RunConfig().model_dump(mode="json")


@dataclass(frozen=True)
class RunSpec:
    """Everything that makes one run, besides its world. ``key`` identifies it.

    Read the settings by section: ``spec.agent.tau``, ``spec.detector.page_hinkley.delta``,
    ``spec.change.start_episode`` (the schema's names, see :mod:`dynrl_cli.config`).
    Build one from a config with :func:`spec_for`, by hand with :func:`make_spec`.
    """

    key: str
    seed: int
    config: RunConfig
    snapshot_episodes: tuple[int, ...] = ()

    @property
    def agent(self) -> AgentConfig:
        return self.config.agent

    @property
    def detector(self) -> DetectorConfig:
        return self.config.detector

    @property
    def reaction(self) -> ReactionConfig:
        return self.config.reaction

    @property
    def change(self) -> ChangeConfig:
        return self.config.change

    @property
    def world(self) -> WorldConfig:
        return self.config.world

    @property
    def episodes(self) -> int:
        return self.config.episodes

    @property
    def max_steps(self) -> int:
        return self.config.max_steps

    @property
    def method(self) -> str:
        return self.config.agent.method

    @property
    def detector_name(self) -> str:
        """The detector the run uses: the detector kind for PD, else ``"none"``."""
        return self.config.detector.kind if self.method == "PD" else "none"

    def with_settings(self, settings: Mapping[str, Any], key: str | None = None) -> RunSpec:
        """This spec with ``settings`` changed (dotted config keys, as ``--set`` takes
        them: ``{"detector.theta_m": 0.05}``), validated by the schema."""
        data = self.config.model_dump(mode="json")
        for k, v in settings.items():
            set_dotted(data, k, copy.deepcopy(v))
        return RunSpec(self.key if key is None else key, self.seed,
                       RunConfig.model_validate(data), self.snapshot_episodes)


def spec_for(cfg: RunConfig, seed: int, key: str) -> RunSpec:
    """The run of ``cfg`` with ``seed``, snapshots as the config says."""
    return RunSpec(key, seed, cfg, tuple(cfg.snapshot_episodes()))


def make_spec(key: str, seed: int, settings: Mapping[str, Any] | None = None,
              snapshot_episodes: Sequence[int] = ()) -> RunSpec:
    """A run built by hand (tests, ``dynrl bench``): the schema's defaults with
    ``settings`` (dotted config keys, e.g. ``{"agent.method": "QL", "episodes": 8}``),
    validated by the schema, and the given snapshots (none by default)."""
    data: dict[str, Any] = {"seeds": [seed]}
    for k, v in (settings or {}).items():
        set_dotted(data, k, copy.deepcopy(v))
    return RunSpec(key, seed, RunConfig.model_validate(data), tuple(snapshot_episodes))


def identity(spec: RunSpec) -> str:
    """What a run computes, as a string: its config without its name, seeds, key and the
    layout's path (runs are grouped by world first, the layout by content), the parts its
    method does not read (:data:`READ_BY`) at the schema's defaults, and its snapshot
    episodes. Runs of one world with the same identity give the same records, so a sweep
    computes each identity once (a QL baseline crossed with detector settings, say)."""
    d = spec.config.model_dump(mode="json")
    for k in ("name", "seeds", "record"):
        d.pop(k)
    d["world"].pop("layout")
    for path, methods in READ_BY.items():
        if spec.method not in methods:
            node, ref = d, _DEFAULTS
            *head, last = path.split(".")
            for p in head:
                node, ref = node[p], ref[p]
            node[last] = ref[last]
    return json.dumps([d, list(spec.snapshot_episodes), spec.seed], sort_keys=True)


def planning_block(spec: RunSpec) -> int:
    """Uniforms per block of a run's planning stream (0 without planning): enough for
    PLAN_BLOCK_STEPS agent steps, one uniform per planning update."""
    if spec.method in R.METHOD_MODELS:
        return spec.agent.planning_steps * PLAN_BLOCK_STEPS
    return spec.reaction.plan_steps * PLAN_BLOCK_STEPS if spec.method == "PD" else 0


def reaction_flags(spec: RunSpec) -> int:
    """The kernel's ``RX_ON`` flags of a run (0: the paper's PD, or QL)."""
    on = 0
    rx = spec.reaction
    if spec.method == "PD":
        if (rx.reset != "mean" or rx.scope != "state" or rx.boost_tau > 0 or rx.bonus_kappa > 0
                or rx.replan_steps > 0 or rx.plan_steps > 0):
            on |= R.ON_REACT
        if (rx.boost_tau > 0 or rx.bonus_kappa > 0) and rx.duration > 0:
            on |= R.ON_SELECT
            if rx.duration_unit == "episodes":
                on |= R.ON_EPDECAY
        if rx.bonus_kappa > 0:
            on |= R.ON_TRACK
        if rx.replan_steps > 0:
            on |= R.ON_MODEL
        if rx.plan_steps > 0:
            on |= R.ON_MODEL | R.ON_PLAN
        if spec.detector.kind == "model":
            on |= R.ON_MODEL | R.ON_MDET
    elif spec.method in R.METHOD_MODELS:
        on |= R.ON_MODEL
        if spec.method == "DynaQPlus":
            on |= R.ON_TRACK
        if spec.agent.planning_steps > 0:
            on |= R.ON_PLAN
    return on


def oracle_episode(spec: RunSpec, layout: Layout, radius_mm: float) -> int:
    """The episode the ``oracle`` resets in (-1: never): t_ES, t_EE (gradual kinds) or
    the closure episode (:mod:`dynrl_cli.world.closure`), by ``detector.oracle_at``."""
    d, c = spec.detector, spec.change
    if d.oracle_at == "closure":
        if d.kind != "oracle" or spec.method != "PD":
            return -1  # computing the closure costs seconds: only for oracle runs
        ep = closure_episode(layout, c.kind, c.start_episode, c.duration_episodes, radius_mm)
        return -1 if ep is None else ep
    gradual = c.kind in ("extend", "retract")
    return c.start_episode + (c.duration_episodes if d.oracle_at == "end" and gradual else 0)


def pack_params(spec: RunSpec, oracle_ep: int, pi: np.ndarray, pf: np.ndarray) -> None:
    """Write the run's agent, detector and change settings into one slot's integer row
    ``pi`` (``kernel.PI_*``) and float row ``pf`` (``kernel.PF_*``)."""
    a, d, c = spec.agent, spec.detector, spec.change
    ph, ad = d.page_hinkley, d.adwin
    pf[K.PF_ALPHA], pf[K.PF_TAU], pf[K.PF_GAMMA] = a.alpha, a.tau, a.gamma
    pf[K.PF_QINIT], pf[K.PF_THETA_M] = a.q_init, d.theta_m
    pf[K.PF_KS] = 2.0 / (d.ema_short + 1.0)
    pf[K.PF_KL] = 2.0 / (d.ema_long + 1.0)
    pf[K.PF_SIGMA], pf[K.PF_REWARD] = spec.world.heading_noise_rad, GOAL_REWARD
    pi[K.PI_DET_KIND] = K.DET_KINDS[d.kind] if spec.method == "PD" else K.DET_NONE
    pi[K.PI_THETA_T], pi[K.PI_SIGLEN] = d.theta_t, d.signal
    pi[K.PI_SIGKIND] = SIGNAL_SMA if d.signal_kind == "sma" else SIGNAL_EMA
    pi[K.PI_FEED] = FEED_LATEST if d.feed == "latest" else FEED_MEAN
    pi[K.PI_RESET] = int(d.reset_history)
    pi[K.PI_CHANGE_KIND] = KINDS[c.kind]
    pi[K.PI_CHANGE_START], pi[K.PI_CHANGE_DUR] = c.start_episode, c.duration_episodes
    pi[K.PI_CHANGE_HOLD] = c.hold_episodes
    pi[K.PI_SAMPLE] = K.SAMPLE_ALL if d.sample == "all" else K.SAMPLE_GREEDY
    pi[K.PI_RESET_TARGET] = (K.TARGET_INCOMING if d.reset_target == "state_and_incoming"
                             else K.TARGET_STATE)
    pi[K.PI_PERIOD] = d.period_episodes
    pi[K.PI_PH_MIN] = ph.min_instances
    pi[K.PI_PH_MODE] = {"up": PH_UP, "down": PH_DOWN, "both": PH_BOTH}[ph.mode]
    pf[K.PF_PH_DELTA], pf[K.PF_PH_THRESH] = ph.delta, ph.threshold
    pf[K.PF_PH_ALPHA], pf[K.PF_AD_DELTA] = ph.alpha, ad.delta
    pi[K.PI_AD_CLOCK], pi[K.PI_AD_MINLEN] = ad.clock, ad.min_window_length
    pi[K.PI_AD_GRACE] = ad.grace_period
    pi[K.PI_AD_BOTH] = int(ad.direction == "both")
    pi[K.PI_ORACLE_EP] = oracle_ep


def pack_reaction(spec: RunSpec, rxi: np.ndarray, rxf: np.ndarray) -> int:
    """Write the run's reaction and model settings into one slot's rows ``rxi``
    (``reactions.RX_*``) and ``rxf`` (``reactions.RXF_*``), zeroing the rest; returns
    the reaction flags (:func:`reaction_flags`)."""
    a, d, rx = spec.agent, spec.detector, spec.reaction
    pd = spec.method == "PD"
    rxi[:] = 0
    rxf[:] = 0.0
    on = reaction_flags(spec)
    rxi[R.RX_ON] = on
    rxi[R.RX_RESET] = R.RESETS[rx.reset]
    rxi[R.RX_SCOPE] = R.SCOPES[rx.scope]
    rxi[R.RX_RADIUS] = rx.radius
    rxi[R.RX_DUR] = rx.duration
    rxi[R.RX_UNIT] = R.UNIT_EPISODES if rx.duration_unit == "episodes" else R.UNIT_VISITS
    rxi[R.RX_TARGET] = int(d.reset_target == "state_and_incoming")
    rxi[R.RX_REPLAN] = rx.replan_steps if pd else 0
    rxi[R.RX_MODEL] = R.METHOD_MODELS.get(spec.method, R.MODEL_NONE)
    rxi[R.RX_PLAN_N] = a.planning_steps if on & R.ON_PLAN else 0
    if pd and on & R.ON_PLAN:  # Dyna-Q planning, opened by a detection
        rxi[R.RX_MODEL] = R.MODEL_DYNA_Q
        rxi[R.RX_PLAN_N] = rx.plan_steps
        rxi[R.RX_PLAN_WIN] = rx.plan_episodes
    rxi[R.RX_GOALBOOT] = int(a.goal_target == "bootstrap")
    rxi[R.RX_MMIN] = d.model.min_count
    rxf[R.RXF_MRARE], rxf[R.RXF_MDRIFT] = d.model.rare, d.model.drift
    rxf[R.RXF_MTHRESH] = d.model.threshold
    rxf[R.RXF_BOOST_TAU] = rx.boost_tau
    rxf[R.RXF_BONUS] = rx.bonus_kappa
    rxf[R.RXF_KAPPA] = a.kappa
    rxf[R.RXF_THETA] = rx.replan_theta
    rxf[R.RXF_HSCALE] = R.ENTROPY_SCALES[d.entropy] if pd else 1.0
    rxf[R.RXF_QINIT] = a.q_init
    return on

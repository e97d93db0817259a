"""The compiled heart of the batch engine: agent, detector and bookkeeping of every slot.

:func:`advance` moves each slot on by as many agent steps as it can without Python:
it keeps choosing actions and moving, a move that cannot touch a wall by the free-move
test of :mod:`dynrl_cli.world.motion` (it ends at p + d) and any other by Pymunk's
queries (:func:`~dynrl_cli.world.physics.native_move`, called from here), until the slot
needs fresh random numbers (NEED_RNG) or has finished its run (DONE). A move is a pure
function of the slot's position, displacement and walls, so a run's trajectory does not
depend on its neighbours.

All state lives in arrays indexed by slot, passed around as one tuple ``st`` (see
:data:`STATE_FIELDS`); the column constants below name their columns.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dynrl_cli.agents import reactions as R
from dynrl_cli.agents.detector import macd_update
from dynrl_cli.agents.qlearning import (
    boltzmann_weights,
    draw_from_weights,
    entropy_from_weights,
    q_learned,
    reset_to_mean,
)
from dynrl_cli.agents.rivals import adwin_update, ph_update
from dynrl_cli.experiment.slots import *  # noqa: F403 - the column constants, used throughout
from dynrl_cli.world.motion import (
    G_AX0,
    G_C0X,
    G_C0Y,
    G_C1X,
    G_C1Y,
    G_CFX,
    G_CFY,
    G_GX0,
    G_NX,
    G_NY,
    G_RADIUS,
    G_STEP,
    G_SX,
    G_SY,
    move_is_free,
)
from dynrl_cli.world.motion import cell as _cell
from dynrl_cli.world.physics import native_move, native_set_wall
from dynrl_cli.world.schedule import goal_moved, wall_progress

#: The ``full`` argument of the kernel's functions. ``None`` gives the *lean* kernel:
#: numba drops every branch under ``full is not None`` before typing it, so Page-Hinkley,
#: ADWIN and the reactions are not compiled (about a third of the cold compile). Any
#: array gives the *full* kernel, with them. Both are cached, each compiled on first use;
#: a batch that needs neither detector nor reaction runs lean
#: (:func:`dynrl_cli.experiment.engine.needs_full`). The code that runs is the same in
#: both, so the records are too.
Full = np.ndarray | None


@nb.njit(cache=True)
def set_wall(g: np.ndarray, si: np.ndarray, sf: np.ndarray, pi: np.ndarray, b: int) -> None:
    """Put slot b's changing wall and goal area where the schedule wants them in its
    current episode."""
    e = si[b, SI_EPISODE]
    kind = pi[b, PI_CHANGE_KIND]
    p = wall_progress(kind, e, pi[b, PI_CHANGE_START], pi[b, PI_CHANGE_DUR], pi[b, PI_CHANGE_HOLD])
    x2 = g[G_C0X] + p * (g[G_C1X] - g[G_C0X])
    y2 = g[G_C0Y] + p * (g[G_C1Y] - g[G_C0Y])
    if (sf[b, SF_W0] != g[G_CFX] or sf[b, SF_W1] != g[G_CFY] or sf[b, SF_W2] != x2
            or sf[b, SF_W3] != y2):
        sf[b, SF_W0] = g[G_CFX]
        sf[b, SF_W1] = g[G_CFY]
        sf[b, SF_W2] = x2
        sf[b, SF_W3] = y2
        si[b, SI_WALL_DIRTY] = 1
    o = G_AX0 if goal_moved(kind, e, pi[b, PI_CHANGE_START]) else G_GX0
    sf[b, SF_GX0] = g[o]
    sf[b, SF_GY0] = g[o + 1]
    sf[b, SF_GX1] = g[o + 2]
    sf[b, SF_GY1] = g[o + 3]


@nb.njit(cache=True, inline="always")
def _policy_row(Q: np.ndarray, pol: np.ndarray, pol_ok: np.ndarray, b: int, s: int,
                tau: float) -> None:
    """Fill slot b's policy cache of state s from Q[b, s] unless it is up to date."""
    if pol_ok[b, s] == 1:
        return
    n = Q.shape[2]
    z, m = boltzmann_weights(Q, b, s, tau, pol, b, s)
    pol[b, s, n + POL_Z] = z
    pol[b, s, n + POL_M] = m
    pol[b, s, n + POL_H] = np.nan
    pol_ok[b, s] = 1


@nb.njit(cache=True, inline="always")
def _sample(Q: np.ndarray, pol: np.ndarray, pol_ok: np.ndarray, b: int, s: int, tau: float,
            u: float) -> int:
    """:func:`~dynrl_cli.agents.qlearning.sample_at` through the policy cache."""
    _policy_row(Q, pol, pol_ok, b, s, tau)
    n = Q.shape[2]
    return draw_from_weights(pol, b, s, n, pol[b, s, n + POL_Z], u)


@nb.njit(cache=True, inline="always")
def _entropy(Q: np.ndarray, pol: np.ndarray, pol_ok: np.ndarray, b: int, s: int,
             tau: float) -> float:
    """:func:`~dynrl_cli.agents.qlearning.entropy_at` through the policy cache."""
    _policy_row(Q, pol, pol_ok, b, s, tau)
    n = Q.shape[2]
    h = pol[b, s, n + POL_H]
    if h != h:  # not computed since Q[b, s] last changed
        h = entropy_from_weights(Q, b, s, tau, pol, b, s, pol[b, s, n + POL_Z],
                                 pol[b, s, n + POL_M])
        pol[b, s, n + POL_H] = h
    return h


@nb.njit(cache=True)
def _record_detection(si: np.ndarray, det_count: np.ndarray, events: np.ndarray, b: int,
                      s: int) -> None:
    """Count a detection in state s of slot b and log (episode, state) while there is room."""
    det_count[b, s] += 1
    si[b, SI_DET_EP] += 1
    n = si[b, SI_NEV]
    if n < events.shape[1]:
        events[b, n, 0] = si[b, SI_EPISODE]
        events[b, n, 1] = s
    si[b, SI_NEV] = n + 1


@nb.njit(cache=True)
def _reset_state(g: np.ndarray, Q: np.ndarray, pol_ok: np.ndarray, b: int, s: int,
                 target: int) -> None:
    """The reaction to a detection in state s: Q(s, .) to its mean; with TARGET_INCOMING
    also Q(s', a') to the mean of Q(s', .) for each neighbour cell s' whose action a'
    points into s. Clears the policy cache of every state it changes."""
    reset_to_mean(Q[b, s])
    pol_ok[b, s] = 0
    if target != TARGET_INCOMING:
        return
    R.incoming_to_mean(int(g[G_NX]), int(g[G_NY]), Q, pol_ok, b, s)


@nb.njit(cache=True)
def _react(g: np.ndarray, st: tuple[np.ndarray, ...], b: int, s: int, replan: bool) -> None:
    """The reactions' answer to a detection in state s of slot b (instead of the reset),
    then (``replan``) a planning sweep. Full kernel only: each caller tests
    ``full is not None`` first, so the lean kernel does not even compile this."""
    R.on_detection(int(g[G_NX]), int(g[G_NY]), st[4], st[23], st[24], st[25], st[26],
                   st[28], st[29], st[31], b, s, st[3][b, PF_GAMMA])
    if replan:
        R.replan(st[4], st[23], st[24], st[25], st[28], st[29], st[31], b,
                 st[3][b, PF_ALPHA], st[3][b, PF_GAMMA])


@nb.njit(cache=True)
def begin_episode(g: np.ndarray, st: tuple[np.ndarray, ...], b: int, full: Full) -> None:
    """Start slot b's current episode: agent at the start, wall and goal per the schedule,
    and the baselines' resets (oracle at its episode, periodic every period). ``full``:
    see :data:`Full`."""
    si, sf, pi, Q = st[0], st[1], st[2], st[4]
    affected = st[16]
    si[b, SI_STEP] = 0
    si[b, SI_DET_EP] = 0
    sf[b, SF_X] = g[G_SX]
    sf[b, SF_Y] = g[G_SY]
    set_wall(g, si, sf, pi, b)
    e = si[b, SI_EPISODE]
    kind = pi[b, PI_DET_KIND]
    rxi = st[24]
    on = rxi[b, R.RX_ON]
    if full is not None and on & (R.ON_EPDECAY | R.ON_PLAN) and e > 0:
        R.new_episode(rxi, st[26], b)
    if kind == DET_ORACLE and e == pi[b, PI_ORACLE_EP]:
        for s in range(Q.shape[1]):
            if affected[b, s]:
                if full is not None and on & R.ON_REACT:
                    _react(g, st, b, s, False)
                else:
                    _reset_state(g, Q, st[23], b, s, pi[b, PI_RESET_TARGET])
                _record_detection(si, st[8], st[21], b, s)
        if full is not None and on & R.ON_REACT:
            R.replan(Q, st[23], rxi, st[25], st[28], st[29], st[31], b, st[3][b, PF_ALPHA],
                     st[3][b, PF_GAMMA])
    elif kind == DET_PERIODIC and e > 0 and e % pi[b, PI_PERIOD] == 0:
        for s in range(Q.shape[1]):  # every state, itself only (no incoming actions)
            _reset_state(g, Q, st[23], b, s, TARGET_STATE)
            _record_detection(si, st[8], st[21], b, s)


@nb.njit(cache=True)
def _end_episode(g: np.ndarray, st: tuple[np.ndarray, ...], b: int, reached: bool,
                 full: Full) -> None:
    si, sf, pf, Q = st[0], st[1], st[3], st[4]
    det_count, vis_flag, vis_list = st[8], st[9], st[10]
    rec_i, rec_f, snap_eps, snap_q, snap_det = st[11], st[12], st[13], st[14], st[15]
    e = si[b, SI_EPISODE]
    rec_i[b, e, RI_STEPS] = si[b, SI_STEP]
    rec_i[b, e, RI_DET] = si[b, SI_DET_EP]
    rec_i[b, e, RI_TRUNC] = 0 if reached else 1
    rec_f[b, e, RF_WALL] = sf[b, SF_W2]
    nv = si[b, SI_NVIS]
    hsum = 0.0
    tau = pf[b, PF_TAU]
    for k in range(nv):
        s = vis_list[b, k]
        hsum += _entropy(Q, st[22], st[23], b, s, tau)
        vis_flag[b, s] = 0
    rec_f[b, e, RF_ENTROPY] = hsum / nv if nv > 0 else np.nan
    si[b, SI_NVIS] = 0
    k = si[b, SI_SNAP_NEXT]
    if k < snap_eps.shape[1] and snap_eps[b, k] == e:
        # element by element: a whole-row assignment compiles numba's shape-mismatch
        # error path (string formatting), seconds of compile time for nothing
        for s in range(Q.shape[1]):
            snap_det[b, k, s] = det_count[b, s]
            for a in range(Q.shape[2]):
                snap_q[b, k, s, a] = Q[b, s, a]
        si[b, SI_SNAP_NEXT] = k + 1
    e += 1
    si[b, SI_EPISODE] = e
    if e >= si[b, SI_N_EPISODES]:
        si[b, SI_STATUS] = DONE
        return
    begin_episode(g, st, b, full)


# not inline="always" (as the small per-step helpers are): inlining it at numba's IR level
# re-typed the three detectors inside advance and cost several seconds of the cold compile, for
# no measurable speed (LLVM still inlines what pays)
@nb.njit(cache=True)
def _detect(pi: np.ndarray, pf: np.ndarray, dfl: np.ndarray, dint: np.ndarray,
            ring: np.ndarray, ad_sc: np.ndarray, ad_tot: np.ndarray, ad_var: np.ndarray,
            ad_cur: np.ndarray, b: int, s: int, h: float, full: Full) -> bool:
    """Feed the entropy sample h of state s to slot b's detector; True on a detection.
    Page-Hinkley and ADWIN exist only in the ``full`` kernel."""
    kind = pi[b, PI_DET_KIND]
    if kind == DET_MACD:
        return macd_update(dfl[b, s], dint[b, s], ring[b, s], h, pi[b, PI_THETA_T],
                           pf[b, PF_THETA_M], pf[b, PF_KS], pf[b, PF_KL], pi[b, PI_SIGLEN],
                           pi[b, PI_SIGKIND], pi[b, PI_FEED], pi[b, PI_RESET] == 1)
    if full is not None and kind == DET_PH:
        return ph_update(dfl[b, s], h, pi[b, PI_PH_MIN], pf[b, PF_PH_DELTA],
                         pf[b, PF_PH_THRESH], pf[b, PF_PH_ALPHA], pi[b, PI_PH_MODE])
    if full is not None and kind == DET_ADWIN:
        d = adwin_update(ad_sc[b, s], ad_tot[b, s], ad_var[b, s], ad_cur[b, s], h,
                         pf[b, PF_AD_DELTA], pi[b, PI_AD_CLOCK], pi[b, PI_AD_MINLEN],
                         pi[b, PI_AD_GRACE])
        return d > 0 or (d < 0 and pi[b, PI_AD_BOTH] == 1)
    return False


# flags returned by advance
F_NEED_RNG, F_DONE = 1, 2


@nb.njit(cache=True)
def advance(g: np.ndarray, segs: np.ndarray, st: tuple[np.ndarray, ...], unif: np.ndarray,
            norm: np.ndarray, hnd: np.ndarray, hits: np.ndarray, nrm: np.ndarray, pq: np.ndarray,
            walls: np.ndarray, fwords: np.ndarray, full: Full) -> tuple[int, int]:
    """Advance every slot as far as it can go without Python (``full``: see :data:`Full`).

    ``hnd``, ``hits``, ``nrm``, ``pq``, ``walls`` and ``fwords`` are the contact space's
    handles, scratch buffers, each slot's changing-wall shapes and filter word
    (:class:`~dynrl_cli.world.physics.ContactSpace`). A slot's changing wall that a new
    episode moved is moved in the space before the slot's next queried move.

    One agent step, in order: choose the action and move, then finish the move (Q update,
    entropy sample and detector, end of episode). The per-step work is written out here,
    on arrays taken from ``st`` once, rather than in functions that take ``st``: passing
    the state tuple to a function costs more than the step itself.

    Returns:
        (steps taken, flags): F_NEED_RNG, F_DONE or-ed together.
    """
    si, sf, pi, pf, Q = st[0], st[1], st[2], st[3], st[4]
    dfl, dint, ring, det_count = st[5], st[6], st[7], st[8]
    vis_flag, vis_list = st[9], st[10]
    ad_sc, ad_tot, ad_var, ad_cur, events, pol, pol_ok = (st[17], st[18], st[19], st[20],
                                                          st[21], st[22], st[23])
    rxi, rxf, rcnt, last, m_s2, m_r, obs, punif = (st[24], st[25], st[26], st[27], st[28],
                                                   st[29], st[30], st[32])
    radius = g[G_RADIUS]
    n_act = Q.shape[2]
    dtheta = 2.0 * math.pi / n_act
    step_len = g[G_STEP]
    K = unif.shape[1]
    taken = 0
    for b in range(si.shape[0]):
        pending = False
        nx = 0.0
        ny = 0.0
        if si[b, SI_STATUS] != RUNNING:
            continue
        tau = pf[b, PF_TAU]
        sigma = pf[b, PF_SIGMA]
        kind = pi[b, PI_DET_KIND]
        watch = kind == DET_MACD or kind == DET_PH or kind == DET_ADWIN  # noqa: SIM109
        sample_all = pi[b, PI_SAMPLE] == SAMPLE_ALL
        on = rxi[b, R.RX_ON]  # reactions, model, planning: 0 for the paper's PD and QL
        goal_boot = rxi[b, R.RX_GOALBOOT] == 1
        hscale = rxf[b, R.RXF_HSCALE]
        p_need = rxi[b, R.RX_PLAN_N] if on & R.ON_PLAN else 0
        wall = sf[b, SF_W0:SF_W3 + 1]  # a view: it follows a wall moved at an episode end
        while True:
            if pending:
                # finish the move that ended at (nx, ny)
                pending = False
                s = si[b, SI_PEND_S]
                a = si[b, SI_PEND_A]
                qmax = Q[b, s, 0]
                for i in range(1, n_act):
                    if Q[b, s, i] > qmax:
                        qmax = Q[b, s, i]
                greedy = Q[b, s, a] >= qmax
                reached = (sf[b, SF_GX0] <= nx <= sf[b, SF_GX1]
                           and sf[b, SF_GY0] <= ny <= sf[b, SF_GY1])
                rew = pf[b, PF_REWARD] if reached else 0.0
                s2 = _cell(g, nx, ny)
                q2max = Q[b, s2, 0]
                for i in range(1, n_act):
                    if Q[b, s2, i] > q2max:
                        q2max = Q[b, s2, i]
                term = reached and not goal_boot
                Q[b, s, a] = q_learned(Q[b, s, a], rew, q2max, term, pf[b, PF_ALPHA],
                                       pf[b, PF_GAMMA])  # eq. 1
                pol_ok[b, s] = 0
                si[b, SI_STEP] += 1
                si[b, SI_STEPS_TOTAL] += 1
                if full is not None and on:
                    R.after_step(Q, pol_ok, rxi, rxf, last, m_s2, m_r, obs, punif, b, s, a,
                                 rew, s2, term, si[b, SI_STEPS_TOTAL], pf[b, PF_ALPHA],
                                 pf[b, PF_GAMMA])
                taken += 1
                if vis_flag[b, s] == 0:
                    vis_flag[b, s] = 1
                    vis_list[b, si[b, SI_NVIS]] = s
                    si[b, SI_NVIS] += 1
                if watch and (greedy or sample_all):
                    h = _entropy(Q, pol, pol_ok, b, s, tau)
                    if hscale != 1.0:  # detector.entropy: nats or bits
                        h = h * hscale
                    if _detect(pi, pf, dfl, dint, ring, ad_sc, ad_tot, ad_var, ad_cur, b, s, h,
                               full):
                        if full is not None and on & R.ON_REACT:
                            _react(g, st, b, s, True)
                        else:
                            _reset_state(g, Q, pol_ok, b, s, pi[b, PI_RESET_TARGET])
                        _record_detection(si, det_count, events, b, s)
                sf[b, SF_X] = nx
                sf[b, SF_Y] = ny
                if reached or si[b, SI_STEP] >= si[b, SI_MAX_STEPS]:
                    _end_episode(g, st, b, reached, full)
                    if si[b, SI_STATUS] != RUNNING:
                        break
            # choose and make the next move
            c = si[b, SI_CURSOR]
            if c >= K or (p_need > 0 and rxi[b, R.RX_PCUR] + p_need > rxi[b, R.RX_PLEN]):
                si[b, SI_STATUS] = NEED_RNG
                break
            si[b, SI_CURSOR] = c + 1
            x = sf[b, SF_X]
            y = sf[b, SF_Y]
            s = _cell(g, x, y)
            if full is not None and on & R.ON_SELECT and rcnt[b, s] > 0:  # a boost or bonus
                a = R.select_action(Q, pol, pol_ok, rxi, rxf, rcnt, last, b, s, tau,
                                    unif[b, c], si[b, SI_STEPS_TOTAL])
            else:
                a = _sample(Q, pol, pol_ok, b, s, tau, unif[b, c])
            theta = a * dtheta + sigma * norm[b, c]
            dx = step_len * math.cos(theta)
            dy = step_len * math.sin(theta)
            si[b, SI_PEND_S] = s
            si[b, SI_PEND_A] = a
            if move_is_free(g, segs, wall, x, y, dx, dy):
                nx = x + dx
                ny = y + dy
            else:
                if si[b, SI_WALL_DIRTY] == 1:
                    native_set_wall(hnd, walls[b, 0], walls[b, 1], sf[b, SF_W0], sf[b, SF_W1],
                                    sf[b, SF_W2], sf[b, SF_W3])
                    si[b, SI_WALL_DIRTY] = 0
                nx, ny = native_move(hnd, hits, nrm, pq, fwords[b], radius, x, y, dx, dy)
            pending = True
    flags = 0
    for b in range(si.shape[0]):
        stat = si[b, SI_STATUS]
        if stat == NEED_RNG:
            flags |= F_NEED_RNG
        elif stat == DONE:
            flags |= F_DONE
    return taken, flags

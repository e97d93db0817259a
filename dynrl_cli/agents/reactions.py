"""What the agent does when its detector fires, and the tabular model of Dyna-Q.

Compiled helpers that the batch kernel (:mod:`dynrl_cli.experiment.kernel`) calls for
the slots whose reaction is not the paper's. Everything a slot needs lives in arrays
indexed by slot (``b``) and state (``s``):

- ``rxi`` (B, N_RXI) int and ``rxf`` (B, N_RXF) float: the reaction's settings and the
  slot's own bookkeeping (columns ``RX_*``, ``RXF_*``);
- ``rcnt`` (B, S): visits or episodes a state's exploration boost / bonus has left;
- ``last`` (B, S, A): the agent step at which (s, a) was last tried (0: never);
- ``m_s2`` (B, S, A) and ``m_r`` (B, S, A): the tabular model, the last observed next
  cell (``UNSEEN``, or ``TERMINAL`` for a transition that ended the episode) and reward;
- ``obs`` (B, S * A): Dyna-Q's observed pairs s * A + a (Dyna-Q+: its visited states) in
  the order first seen, ``rxi[b, RX_NOBS]`` of them;
- ``prio`` (B, S * A): the priorities of prioritised sweeping (0: not queued);
- ``punif`` (B, P): the uniforms of the planning stream, ``rxi[b, RX_PCUR]`` used.

The world is continuous: a cell and an action do not determine the next cell or the
reward (the position inside the cell and the heading noise do), so the model that keeps
the *last* observed outcome of (cell, action) is an approximation, as in Dyna-Q applied
to any aggregated state.

Reactions (applied to every state of the scope: the detected state, the states within
``radius`` cells of it, or those of its 8 neighbours whose greedy action leads into it):

- reset Q(s, .) to a value: its mean (the paper), 0, Q0, its minimum, or leave it;
- an exploration boost: the state's temperature becomes ``boost_tau`` and decays linearly
  back to tau over ``duration`` visits (or episodes);
- an exploration bonus: for ``duration`` visits (or episodes) actions are drawn from the
  Boltzmann policy of Q(s, a) + kappa * sqrt(steps since (s, a) was last tried);
- replanning: prioritised sweeping, ``replan_steps`` updates from the model, seeded with
  the pairs that lead into the detected states;
- planning for a while: Dyna-Q's planning (``plan_steps`` updates after every real step)
  switched on for ``plan_episodes`` episodes by a detection (``RX_PLAN_WIN`` > 0; with 0,
  as for Dyna-Q itself, planning is always on).

The *model detector* (``detector.kind: model``, :func:`model_contradiction`) also lives
here: ``mcnt`` (B, S, A, N_OUTCOMES + 1) counts each pair's outcomes over the real steps
and keeps its CUSUM of surprises. ``rxi[b, RX_PUPD]`` counts the planning updates of the
current episode (every kind: Dyna's, a window's, replanning's), the ``plan_updates`` record.

Boosted and bonus draws never use (nor leave) a valid policy-cache row: they write their
own weights into ``pol[b, s]`` and clear ``pol_ok[b, s]``, so the cache (and the entropy
the detector sees) keeps describing the Boltzmann policy of Q at the agent's tau.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dynrl_cli.agents.qlearning import draw_from_weights, q_learned

# rxi columns: settings, then the slot's bookkeeping
# (RX_PUPD: the planning updates made so far in the current episode, every kind counted;
# RX_MMIN: the model detector's min_count)
(RX_ON, RX_RESET, RX_SCOPE, RX_RADIUS, RX_DUR, RX_UNIT, RX_TARGET, RX_REPLAN, RX_MODEL,
 RX_PLAN_N, RX_PCUR, RX_PLEN, RX_NOBS, RX_GOALBOOT, RX_PLAN_WIN, RX_PLAN_LEFT,
 RX_PUPD, RX_MMIN) = range(18)
N_RXI = 18
# rxf columns
(RXF_BOOST_TAU, RXF_BONUS, RXF_KAPPA, RXF_THETA, RXF_HSCALE, RXF_QINIT, RXF_MRARE, RXF_MDRIFT,
 RXF_MTHRESH) = range(9)
N_RXF = 9

# RX_ON flags
ON_REACT = 1  # the reaction to a detection is not the paper's: call on_detection
ON_SELECT = 2  # boost or bonus: a state with rcnt > 0 draws through select_action
ON_TRACK = 4  # keep `last` (the bonus, Dyna-Q+)
ON_MODEL = 8  # keep the tabular model (Dyna, replanning)
ON_PLAN = 16  # Dyna planning after every real step
ON_EPDECAY = 32  # boost / bonus counts down in episodes (else in visits)
ON_MDET = 64  # the model detector: count each pair's outcomes, report a contradiction

RESET_MEAN, RESET_ZERO, RESET_QINIT, RESET_MIN, RESET_NONE = 0, 1, 2, 3, 4
RESETS = {"mean": RESET_MEAN, "zero": RESET_ZERO, "q_init": RESET_QINIT, "min": RESET_MIN,
          "none": RESET_NONE}
SCOPE_STATE, SCOPE_RADIUS, SCOPE_GREEDY_IN = 0, 1, 2
SCOPES = {"state": SCOPE_STATE, "radius": SCOPE_RADIUS, "greedy_in": SCOPE_GREEDY_IN}
UNIT_VISITS, UNIT_EPISODES = 0, 1
MODEL_NONE, MODEL_DYNA_Q, MODEL_DYNA_QPLUS = 0, 1, 2
METHOD_MODELS = {"DynaQ": MODEL_DYNA_Q, "DynaQPlus": MODEL_DYNA_QPLUS}
#: Entropy scales for the detector's input (``detector.entropy``): the normalised entropy
#: in [0, 1] times this factor.
ENTROPY_SCALES = {"normalised": 1.0, "nats": math.log(8.0), "bits": 3.0}

UNSEEN, TERMINAL = -1, -2
#: Outcome bins of the model detector: the next cell's offset (sign of di, sign of dj), 9
#: bins, and the end of the episode (the goal reached).
N_OUTCOMES = 10


@nb.njit(cache=True, inline="always")
def outcome_bin(nx: int, s: int, s2: int, term: bool) -> int:
    """The outcome bin of a step from cell s to cell s2 (``term``: it reached the goal)."""
    if term:
        return N_OUTCOMES - 1
    di = s2 % nx - s % nx
    dj = s2 // nx - s // nx
    return (min(1, max(-1, di)) + 1) * 3 + min(1, max(-1, dj)) + 1


@nb.njit(cache=True)
def model_contradiction(mcnt: np.ndarray, rxi: np.ndarray, rxf: np.ndarray, b: int, s: int,
                        a: int, o: int) -> bool:
    """The model detector's sequential test of one real step of (s, a) with outcome o.

    ``mcnt[b, s, a]`` holds the pair's outcome counts (N_OUTCOMES) and its statistic g.
    The step is *surprising* when the pair was tried at least ``min_count`` times and o
    had a share below ``rare`` of them (the model says it hardly happens); g follows
    g = max(0, g + 1) on a surprising step, max(0, g - drift) on any other, a CUSUM of
    surprises. Returns True (a detection in s) when g reaches ``threshold``; the pair then
    forgets its counts (its model restarts from the new outcome) and g. A rare outcome of
    an unchanged room surprises once in a while; a change makes the same surprise repeat."""
    row = mcnt[b, s, a]
    n = 0.0
    for k in range(N_OUTCOMES):
        n += row[k]
    surprise = n >= rxi[b, RX_MMIN] and row[o] < rxf[b, RXF_MRARE] * n
    g = row[N_OUTCOMES]
    g = g + 1.0 if surprise else max(0.0, g - rxf[b, RXF_MDRIFT])
    if g >= rxf[b, RXF_MTHRESH]:
        for k in range(N_OUTCOMES + 1):
            row[k] = 0.0
        row[o] = 1.0
        return True
    row[N_OUTCOMES] = g
    row[o] += 1.0
    return False


@nb.njit(cache=True)
def reset_row(q_s: np.ndarray, rule: int, q_init: float) -> None:
    """Reset one state's Q-values: all to their mean (the paper), 0, Q0, their minimum,
    or leave them (RESET_NONE)."""
    if rule == RESET_NONE:
        return
    if rule == RESET_MEAN:
        v = q_s.mean()
    elif rule == RESET_ZERO:
        v = 0.0
    elif rule == RESET_QINIT:
        v = q_init
    else:
        v = q_s.min()
    for a in range(q_s.shape[0]):
        q_s[a] = v


@nb.njit(cache=True, inline="always")
def _direction(a: int, n_act: int) -> tuple[int, int]:
    """The cell offset (di, dj) that action a points to (8 actions: the 8 neighbours)."""
    th = a * 2.0 * math.pi / n_act
    return int(round(math.cos(th))), int(round(math.sin(th)))


@nb.njit(cache=True)
def greedy_action(q_s: np.ndarray) -> int:
    """The first action of largest Q-value."""
    best = 0
    for a in range(1, q_s.shape[0]):
        if q_s[a] > q_s[best]:
            best = a
    return best


@nb.njit(cache=True)
def scope_states(nx: int, ny: int, Qb: np.ndarray, s: int, scope: int, radius: int,
                 out: np.ndarray) -> int:
    """The states a detection in s reacts in, written to ``out``; returns how many.

    SCOPE_STATE: s. SCOPE_RADIUS: every cell within ``radius`` cells of s (Chebyshev
    distance: a square of side 2 radius + 1, cut by the room's edge), row by row.
    SCOPE_GREEDY_IN: s, then each neighbour cell whose greedy action (per ``Qb``, the
    slot's (S, A) table) leads into s, in action order.
    """
    i = s % nx
    j = s // nx
    if scope == SCOPE_RADIUS:
        n = 0
        for j2 in range(max(0, j - radius), min(ny, j + radius + 1)):
            for i2 in range(max(0, i - radius), min(nx, i + radius + 1)):
                out[n] = j2 * nx + i2
                n += 1
        return n
    out[0] = s
    n = 1
    if scope == SCOPE_GREEDY_IN:
        n_act = Qb.shape[1]
        for a in range(n_act):
            di, dj = _direction(a, n_act)
            i2 = i - di
            j2 = j - dj
            if (di != 0 or dj != 0) and 0 <= i2 < nx and 0 <= j2 < ny:
                s2 = j2 * nx + i2
                if greedy_action(Qb[s2]) == a:
                    out[n] = s2
                    n += 1
    return n


@nb.njit(cache=True)
def incoming_to_mean(nx: int, ny: int, Q: np.ndarray, pol_ok: np.ndarray, b: int,
                      s: int) -> None:
    """``detector.reset_target: state_and_incoming``: Q(s', a') to the mean of Q(s', .)
    for each neighbour s' whose action a' points into s."""
    i = s % nx
    j = s // nx
    n_act = Q.shape[2]
    for a in range(n_act):
        di, dj = _direction(a, n_act)
        i2 = i - di
        j2 = j - dj
        if 0 <= i2 < nx and 0 <= j2 < ny and (di != 0 or dj != 0):
            q2 = Q[b, j2 * nx + i2]
            q2[a] = q2.mean()
            pol_ok[b, j2 * nx + i2] = 0


@nb.njit(cache=True)
def pair_priority(Qb: np.ndarray, m_s2b: np.ndarray, m_rb: np.ndarray, s: int, a: int,
                  gamma: float) -> float:
    """|model target - Q(s, a)| of one pair of the slot's model (0 for an unseen pair)."""
    s2 = m_s2b[s, a]
    if s2 == UNSEEN:
        return 0.0
    if s2 == TERMINAL:
        target = m_rb[s, a]
    else:
        q2 = Qb[s2, 0]
        for k in range(1, Qb.shape[1]):
            if Qb[s2, k] > q2:
                q2 = Qb[s2, k]
        target = m_rb[s, a] + gamma * q2
    return abs(target - Qb[s, a])


@nb.njit(cache=True)
def queue_predecessors(Qb: np.ndarray, m_s2b: np.ndarray, m_rb: np.ndarray,
                       priob: np.ndarray, s: int, gamma: float, theta: float) -> None:
    """Queue every pair the model says leads into s, at its priority if above theta
    (a queued pair keeps the larger of its two priorities)."""
    S, A = m_s2b.shape
    for ps in range(S):
        for pa in range(A):
            if m_s2b[ps, pa] == s:
                p = pair_priority(Qb, m_s2b, m_rb, ps, pa, gamma)
                k = ps * A + pa
                if p > theta and p > priob[k]:
                    priob[k] = p


@nb.njit(cache=True)
def sweep(Qb: np.ndarray, pol_okb: np.ndarray, m_s2b: np.ndarray, m_rb: np.ndarray,
          priob: np.ndarray, n: int, alpha: float, gamma: float, theta: float,
          log: np.ndarray) -> int:
    """Prioritised sweeping on one slot's tables: up to n times, take the queued pair of
    highest priority (the lowest index among equals), update its Q-value from the model
    (eq. 1 with the model's reward and next cell), and queue the pairs leading into its
    state. Writes each updated pair s * A + a to ``log`` while there is room (a length-0
    array logs nothing). Returns the number of updates."""
    A = Qb.shape[1]
    done = 0
    for _ in range(n):
        best = -1
        bp = 0.0
        for k in range(priob.shape[0]):
            if priob[k] > bp:
                bp = priob[k]
                best = k
        if best < 0:
            break
        priob[best] = 0.0
        s = best // A
        a = best % A
        s2 = m_s2b[s, a]
        term = s2 == TERMINAL
        q2 = 0.0
        if not term:
            q2 = Qb[s2, 0]
            for k in range(1, A):
                if Qb[s2, k] > q2:
                    q2 = Qb[s2, k]
        Qb[s, a] = q_learned(Qb[s, a], m_rb[s, a], q2, term, alpha, gamma)
        pol_okb[s] = 0
        if done < log.shape[0]:
            log[done] = best
        done += 1
        queue_predecessors(Qb, m_s2b, m_rb, priob, s, gamma, theta)
    return done


@nb.njit(cache=True, inline="always")
def boost_temperature(tau: float, boost_tau: float, left: int, duration: int) -> float:
    """The temperature of a boosted state with ``left`` of ``duration`` visits (or
    episodes) to go: ``boost_tau`` right after the detection, back to tau linearly."""
    if boost_tau <= 0.0 or duration <= 0:
        return tau
    return tau + (boost_tau - tau) * left / duration


@nb.njit(cache=True, inline="always")
def bonus_value(kappa: float, now: int, last_tried: int) -> float:
    """Dyna-Q+'s exploration bonus kappa * sqrt(tau), tau the agent steps since the pair
    was last tried."""
    return kappa * math.sqrt(now - last_tried)


@nb.njit(cache=True)
def select_action(Q: np.ndarray, pol: np.ndarray, pol_ok: np.ndarray, rxi: np.ndarray,
                  rxf: np.ndarray, rcnt: np.ndarray, last: np.ndarray, b: int, s: int,
                  tau: float, u: float, now: int) -> int:
    """Draw an action in a state whose boost or bonus is on (``rcnt[b, s] > 0``):
    Boltzmann over Q(s, a) + bonus at the boosted temperature, by inverse CDF with u.
    The weights go to ``pol[b, s]``, whose cache entry is cleared; with durations in
    visits, the state's count goes down by one."""
    n = Q.shape[2]
    left = rcnt[b, s]
    t = boost_temperature(tau, rxf[b, RXF_BOOST_TAU], left, rxi[b, RX_DUR])
    kappa = rxf[b, RXF_BONUS]
    m = -np.inf
    for a in range(n):
        v = Q[b, s, a] + (bonus_value(kappa, now, last[b, s, a]) if kappa > 0.0 else 0.0)
        pol[b, s, a] = v
        if v > m:
            m = v
    z = 0.0
    for a in range(n):
        e = math.exp((pol[b, s, a] - m) / t)
        pol[b, s, a] = e
        z += e
    pol_ok[b, s] = 0
    if rxi[b, RX_ON] & ON_EPDECAY == 0:
        rcnt[b, s] = left - 1
    return draw_from_weights(pol, b, s, n, z, u)


@nb.njit(cache=True)
def on_detection(nx: int, ny: int, Q: np.ndarray, pol_ok: np.ndarray, rxi: np.ndarray,
                 rxf: np.ndarray, rcnt: np.ndarray, m_s2: np.ndarray, m_r: np.ndarray,
                 prio: np.ndarray, b: int, s: int, gamma: float) -> None:
    """React to a detection in state s of slot b: in every state of the scope, reset
    Q(s, .) by the rule, start the boost / bonus and, for replanning, queue the pairs
    leading into it (the sweep itself is :func:`replan`)."""
    r = rxi[b, RX_RADIUS] if rxi[b, RX_SCOPE] == SCOPE_RADIUS else 1
    buf = np.empty((2 * r + 1) * (2 * r + 1), dtype=np.int64)
    n = scope_states(nx, ny, Q[b], s, rxi[b, RX_SCOPE], r, buf)
    rule = rxi[b, RX_RESET]
    q0 = rxf[b, RXF_QINIT]
    dur = rxi[b, RX_DUR] if rxi[b, RX_ON] & ON_SELECT else 0
    for k in range(n):
        s2 = buf[k]
        reset_row(Q[b, s2], rule, q0)
        pol_ok[b, s2] = 0
        if dur > 0:
            rcnt[b, s2] = dur
    if rxi[b, RX_TARGET] == 1:
        incoming_to_mean(nx, ny, Q, pol_ok, b, s)
    if rxi[b, RX_PLAN_WIN] > 0:
        rxi[b, RX_PLAN_LEFT] = rxi[b, RX_PLAN_WIN] + 1  # this episode, then plan_episodes
    if rxi[b, RX_REPLAN] > 0:
        for k in range(n):
            queue_predecessors(Q[b], m_s2[b], m_r[b], prio[b], buf[k], gamma,
                               rxf[b, RXF_THETA])


@nb.njit(cache=True)
def replan(Q: np.ndarray, pol_ok: np.ndarray, rxi: np.ndarray, rxf: np.ndarray,
           m_s2: np.ndarray, m_r: np.ndarray, prio: np.ndarray, b: int, alpha: float,
           gamma: float) -> None:
    """The replanning reaction: ``replan_steps`` prioritised-sweeping updates from what
    :func:`on_detection` queued; the queue is emptied afterwards."""
    n = rxi[b, RX_REPLAN]
    if n <= 0:
        return
    rxi[b, RX_PUPD] += sweep(Q[b], pol_ok[b], m_s2[b], m_r[b], prio[b], n, alpha, gamma,
                             rxf[b, RXF_THETA], np.empty(0, dtype=np.int64))
    prio[b] = 0.0


@nb.njit(cache=True)
def decay_episode(rcnt: np.ndarray, b: int) -> None:
    """One episode passed: every boost / bonus counted in episodes goes down by one."""
    for s in range(rcnt.shape[1]):
        if rcnt[b, s] > 0:
            rcnt[b, s] -= 1


@nb.njit(cache=True)
def new_episode(rxi: np.ndarray, rcnt: np.ndarray, b: int) -> None:
    """Counts that go down once per episode: boosts and bonuses in episodes, and the
    planning window a detection opened."""
    if rxi[b, RX_ON] & ON_EPDECAY:
        decay_episode(rcnt, b)
    if rxi[b, RX_PLAN_LEFT] > 0:
        rxi[b, RX_PLAN_LEFT] -= 1


@nb.njit(cache=True)
def after_step(Q: np.ndarray, pol_ok: np.ndarray, rxi: np.ndarray, rxf: np.ndarray,
               last: np.ndarray, m_s2: np.ndarray, m_r: np.ndarray, obs: np.ndarray,
               punif: np.ndarray, b: int, s: int, a: int, rew: float, s2: int, term: bool,
               now: int, alpha: float, gamma: float) -> None:
    """After the real Q update of (s, a): note when it was tried, learn the model's
    outcome, and for Dyna-Q / Dyna-Q+ make the planning updates.

    Dyna-Q draws a pair uniformly from those observed; Dyna-Q+ a visited state uniformly
    and an action uniformly (an untried action is modelled as leading back to the same
    cell with reward 0, as in Sutton and Barto) and adds kappa * sqrt(steps since the
    pair was last tried) to the modelled reward. One uniform of the planning stream per
    update.
    """
    on = rxi[b, RX_ON]
    A = Q.shape[2]
    if on & ON_TRACK:
        last[b, s, a] = now
    if on & ON_MODEL:
        model = rxi[b, RX_MODEL]
        if model == MODEL_DYNA_Q and m_s2[b, s, a] == UNSEEN:
            obs[b, rxi[b, RX_NOBS]] = s * A + a
            rxi[b, RX_NOBS] += 1
        elif model == MODEL_DYNA_QPLUS:
            seen = False
            for k in range(A):
                if m_s2[b, s, k] != UNSEEN:
                    seen = True
            if not seen:
                obs[b, rxi[b, RX_NOBS]] = s
                rxi[b, RX_NOBS] += 1
        m_s2[b, s, a] = TERMINAL if term else s2
        m_r[b, s, a] = rew
    if on & ON_PLAN == 0 or (rxi[b, RX_PLAN_WIN] > 0 and rxi[b, RX_PLAN_LEFT] == 0):
        return
    n_obs = rxi[b, RX_NOBS]
    plus = rxi[b, RX_MODEL] == MODEL_DYNA_QPLUS
    kappa = rxf[b, RXF_KAPPA]
    c = rxi[b, RX_PCUR]
    for _ in range(rxi[b, RX_PLAN_N]):
        u = punif[b, c]
        c += 1
        if plus:
            k = min(int(u * n_obs * A), n_obs * A - 1)
            ps = obs[b, k // A]
            pa = k % A
        else:
            k = min(int(u * n_obs), n_obs - 1)
            ps = obs[b, k] // A
            pa = obs[b, k] % A
        nxt = m_s2[b, ps, pa]
        r = m_r[b, ps, pa]
        if nxt == UNSEEN:  # Dyna-Q+ only: an untried action, back to ps with reward 0
            nxt = ps
            r = 0.0
        if plus:
            r += bonus_value(kappa, now, last[b, ps, pa])
        t = nxt == TERMINAL
        q2 = 0.0
        if not t:
            q2 = Q[b, nxt, 0]
            for i in range(1, A):
                if Q[b, nxt, i] > q2:
                    q2 = Q[b, nxt, i]
        Q[b, ps, pa] = q_learned(Q[b, ps, pa], r, q2, t, alpha, gamma)
        pol_ok[b, ps] = 0
    rxi[b, RX_PCUR] = c
    rxi[b, RX_PUPD] += rxi[b, RX_PLAN_N]

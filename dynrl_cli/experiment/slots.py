"""The column layout of the batch engine's per-slot arrays (:mod:`dynrl_cli.experiment.kernel`).

Every array of the kernel's state tuple is indexed by slot; these constants name the
columns of the small ones (status and counters, floats, parameters, records), the
detector kinds and the order of the tuple itself. The kernel imports them all; the engine
and the spec reach them through the kernel (``K.SI_STATUS``).
"""

from __future__ import annotations

# slot status
RUNNING, NEED_RNG, DONE, EMPTY = 0, 3, 4, 5

# slot int state
(SI_STATUS, SI_EPISODE, SI_STEP, SI_DET_EP, SI_CURSOR, SI_NVIS, SI_PEND_S, SI_PEND_A,
 SI_WALL_DIRTY, SI_N_EPISODES, SI_MAX_STEPS, SI_SNAP_NEXT, SI_STEPS_TOTAL, SI_NEV) = range(14)
N_SI = 14
# slot float state: position, changing wall, current goal area
(SF_X, SF_Y, SF_W0, SF_W1, SF_W2, SF_W3, SF_GX0, SF_GY0, SF_GX1, SF_GY1) = range(10)
N_SF = 10
# per-slot float parameters
(PF_ALPHA, PF_TAU, PF_GAMMA, PF_QINIT, PF_THETA_M, PF_KS, PF_KL, PF_SIGMA, PF_REWARD,
 PF_PH_DELTA, PF_PH_THRESH, PF_PH_ALPHA, PF_AD_DELTA) = range(13)
N_PF = 13
# per-slot int parameters
(PI_DET_KIND, PI_THETA_T, PI_SIGLEN, PI_SIGKIND, PI_FEED, PI_RESET, PI_CHANGE_KIND,
 PI_CHANGE_START, PI_CHANGE_DUR, PI_CHANGE_HOLD, PI_SAMPLE, PI_RESET_TARGET, PI_PERIOD,
 PI_PH_MIN, PI_PH_MODE, PI_AD_CLOCK, PI_AD_MINLEN, PI_AD_GRACE, PI_AD_BOTH,
 PI_ORACLE_EP) = range(20)
N_PI = 20
# records
# RI_PLAN: the planning updates of the episode (Dyna's, a planning window's and replanning's);
# RI_TRIG: an input, not a record: 1 where the `random` trigger fires (drawn before the run)
RI_STEPS, RI_DET, RI_TRUNC, RI_PLAN, RI_TRIG = 0, 1, 2, 3, 4
N_RI = 5
RF_WALL, RF_ENTROPY = 0, 1
N_RF = 2

# detector kinds (method QL is DET_NONE)
DET_NONE, DET_MACD, DET_PH, DET_ADWIN, DET_ORACLE, DET_PERIODIC, DET_RANDOM, DET_MODEL = range(8)
DET_KINDS = {"none": DET_NONE, "macd": DET_MACD, "page_hinkley": DET_PH, "adwin": DET_ADWIN,
             "oracle": DET_ORACLE, "periodic": DET_PERIODIC, "random": DET_RANDOM,
             "model": DET_MODEL}
SAMPLE_GREEDY, SAMPLE_ALL = 0, 1
TARGET_STATE, TARGET_INCOMING = 0, 1

#: The arrays of the state tuple ``st``, in order (shapes: B slots, S states, A actions).
STATE_FIELDS = ("si", "sf", "pi", "pf", "Q", "dfl", "dint", "ring", "det_count", "vis_flag",
                "vis_list", "rec_i", "rec_f", "snap_eps", "snap_q", "snap_det", "affected",
                "ad_sc", "ad_tot", "ad_var", "ad_cur", "events", "pol", "pol_ok",
                # reactions and the tabular model (dynrl_cli.agents.reactions)
                "rxi", "rxf", "rcnt", "last", "m_s2", "m_r", "obs", "prio", "punif",
                # the model detector's outcome counts and statistic (B, S, A, reactions.N_OUTCOMES + 1)
                "mcnt")

# The policy cache ``pol`` (B, S, A + 3) of each state: the Boltzmann weights
# exp((Q(s, a) - M) / tau) of its A actions, then their sum, M = max_a Q(s, a), and the
# entropy (NaN until asked for). ``pol_ok[b, s]`` says whether the row matches Q[b, s];
# every write to Q[b, s] clears it. The weights are the very numbers sample_at and
# entropy_at compute, in the same order, so using them changes no result; it saves the
# exponentials of the next visit and of the entropy (Boltzmann weights, see docs/performance.md).
POL_Z, POL_M, POL_H = 0, 1, 2  # offsets after the A weights

__all__ = [
    'RUNNING', 'NEED_RNG', 'DONE', 'EMPTY', 'SI_STATUS', 'SI_EPISODE',
    'SI_STEP', 'SI_DET_EP', 'SI_CURSOR', 'SI_NVIS', 'SI_PEND_S', 'SI_PEND_A',
    'SI_WALL_DIRTY', 'SI_N_EPISODES', 'SI_MAX_STEPS', 'SI_SNAP_NEXT', 'SI_STEPS_TOTAL',
    'SI_NEV', 'N_SI', 'SF_X', 'SF_Y', 'SF_W0', 'SF_W1', 'SF_W2', 'SF_W3',
    'SF_GX0', 'SF_GY0', 'SF_GX1', 'SF_GY1', 'N_SF', 'PF_ALPHA', 'PF_TAU', 'PF_GAMMA',
    'PF_QINIT', 'PF_THETA_M', 'PF_KS', 'PF_KL', 'PF_SIGMA', 'PF_REWARD', 'PF_PH_DELTA',
    'PF_PH_THRESH', 'PF_PH_ALPHA', 'PF_AD_DELTA', 'N_PF', 'PI_DET_KIND', 'PI_THETA_T',
    'PI_SIGLEN', 'PI_SIGKIND', 'PI_FEED', 'PI_RESET', 'PI_CHANGE_KIND', 'PI_CHANGE_START',
    'PI_CHANGE_DUR', 'PI_CHANGE_HOLD', 'PI_SAMPLE', 'PI_RESET_TARGET', 'PI_PERIOD',
    'PI_PH_MIN', 'PI_PH_MODE', 'PI_AD_CLOCK', 'PI_AD_MINLEN', 'PI_AD_GRACE', 'PI_AD_BOTH',
    'PI_ORACLE_EP', 'N_PI', 'RI_STEPS', 'RI_DET', 'RI_TRUNC', 'RI_PLAN', 'RI_TRIG', 'N_RI', 'RF_WALL',
    'RF_ENTROPY', 'N_RF', 'DET_NONE', 'DET_MACD', 'DET_PH', 'DET_ADWIN', 'DET_ORACLE',
    'DET_PERIODIC', 'DET_RANDOM', 'DET_MODEL', 'DET_KINDS', 'SAMPLE_GREEDY', 'SAMPLE_ALL', 'TARGET_STATE',
    'TARGET_INCOMING', 'STATE_FIELDS', 'POL_Z', 'POL_M', 'POL_H'
]

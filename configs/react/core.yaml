# The core of the reactions study (docs/beyond.md): the paper's room and slow extension,
# the change in the middle (t_ES = 500) and late (t_ES = 1500), 20 seeds, 2500 episodes.
# Each row is one way to react to a change, or a baseline without a detector:
#   ql:            plain Q-learning (no detector)
#   macd_paper:    the paper's PD (entropy-MACD, reset Q(s, .) to its mean)
#   ph_paper:      Page-Hinkley on the same entropy samples, the paper's reset
#   ph_zero:       Page-Hinkley, reset Q(s, .) to 0
#   ph_r1min:      Page-Hinkley, every cell within 1 cell reset to its minimum
#   ph_plan20:     Page-Hinkley, the paper's reset plus a planning window (20 Dyna-Q
#                  updates per step for 100 episodes): the former configs/react.yaml
#   macd_plan20:   the paper's detector with the same planning window
#   oracle_paper:  the affected states reset to their mean at closure (a perfect detector)
#   oracle_plan20: the same oracle opening the planning window
#   dynaq20:       Dyna-Q, 20 planning updates after every step, no detector
# 10 rows x 2 starts x 20 seeds = 400 runs.
#
#   dynrl sweep --config configs/react/core.yaml        # -> results/react-core/
name: react-core
base: ../pd.yaml
variants:
  ql: {agent.method: QL}
  macd_paper: {detector.kind: macd}
  ph_paper: {detector.kind: page_hinkley}
  ph_zero: {detector.kind: page_hinkley, reaction.reset: zero}
  ph_r1min: {detector.kind: page_hinkley, reaction.reset: min, reaction.scope: radius, reaction.radius: 1}
  ph_plan20: {detector.kind: page_hinkley, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_plan20: {detector.kind: macd, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  oracle_paper: {detector.kind: oracle, detector.oracle_at: closure}
  oracle_plan20: {detector.kind: oracle, detector.oracle_at: closure, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  dynaq20: {agent.method: DynaQ, agent.planning_steps: 20}
grid:
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500

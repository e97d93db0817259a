# The paper's type (2) change as the disc feels it: in layouts/gradual.yaml the
# shortest path grows steadily while the wall extends (532 -> 590 mm, then 629 mm once
# the right-hand gap closes), so Q-learning can re-converge. Changes at 500 and 1500
# (two starts, so that `dynrl findings results/react-gradual` can judge findings 1-3).
# QL, the paper's PD, Page-Hinkley with 20 planning updates per step for 100 episodes
# after a detection (the former configs/react.yaml), the same fired by the oracle, and Dyna-Q.
# 5 methods x 2 starts x 20 seeds = 200 runs of 2500 episodes.
#
#   dynrl sweep --config configs/react/gradual.yaml       # -> results/react-gradual/
name: react-gradual
base: ../pd.yaml
variants:
  ql: {agent.method: QL}
  paper: {}
  plan20: {detector.kind: page_hinkley, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  oracle_plan20: {detector.kind: oracle, detector.oracle_at: closure,
                  reaction.plan_steps: 20, reaction.plan_episodes: 100}
  dynaq: {agent.method: DynaQ, agent.planning_steps: 5}
grid:
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500
  world.layout: layouts/gradual.yaml

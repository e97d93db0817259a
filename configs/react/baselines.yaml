# The references of reactions.yaml and oracle.yaml, in the same room, schedule and seeds:
# plain Q-learning (QL, the paper's baseline) and the tabular model-based agents a
# reader of this field expects next to it, Dyna-Q and Dyna-Q+ (Sutton and Barto), with
# 5 planning updates after every real step (Dyna-Q also with 20, as many as the plan20
# reaction makes while its window is open; Dyna-Q+: bonus kappa = 0.001 per
# sqrt(agent step)). Their tabular model keeps the last observed outcome of (cell,
# action): an approximation, the room being continuous.
# 4 methods x 2 kinds x 2 starts x 20 seeds = 320 runs of 2500 episodes.
#
#   dynrl sweep --config configs/react/baselines.yaml     # -> results/react-baselines/
name: react-baselines
base: ../pd.yaml
variants:
  ql: {agent.method: QL}
  dynaq: {agent.method: DynaQ, agent.planning_steps: 5}
  dynaq20: {agent.method: DynaQ, agent.planning_steps: 20}
  dynaqplus: {agent.method: DynaQPlus, agent.planning_steps: 5, agent.kappa: 0.001}
grid:
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500

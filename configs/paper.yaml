# The paper's experiment (its section 5): QL and PD, each with the change starting
# early (t_EB = 50), in the middle (t_EM = 500) and late (t_EL = 1500) in learning.
# 2 methods x 3 change starts x 20 seeds = 120 runs of 5000 episodes, one table.
#
#   dynrl sweep --config configs/paper.yaml            # -> results/paper/
name: paper
base: pd.yaml                  # relative to this file
grid:
  agent.method: [QL, PD]
  change.start_episode: [50, 500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 5000

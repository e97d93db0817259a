# A few minutes' look at the method: QL and PD on the paper's room, the wall starting to
# extend at episode 300 (its change takes 175 episodes), 800 episodes, 10 seeds each =
# 20 runs. The README's first command:
#
#   dynrl run quick            # -> results/quick-<hash>/
name: quick
base: ../pd.yaml
grid:
  agent.method: [QL, PD]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
set:
  episodes: 800
  change.start_episode: 300

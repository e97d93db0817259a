# The post-change-room control of the paper's experiment: the same methods and seeds
# learning the room as it is after the change (the wall at its final length) from episode
# 0. What they settle at is the level a changed run must come back to (`recovery` in
# `dynrl plot ... --control`, the closed room's line in figs. 2 and 3 and in the entropy
# figure), and `area_window_vs_closed` compares each changed run with its seed here.
# QL and PD, 20 seeds = 40 runs of 5000 episodes.
#
#   dynrl sweep --config configs/sweeps/closed_room.yaml   # -> results/closed_room/
name: closed_room
base: ../pd.yaml
grid:
  agent.method: [QL, PD]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  change.kind: abrupt
  change.start_episode: 0

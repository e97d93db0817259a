# The post-change-room control of a moved goal (`change.kind: goal` in
# configs/detectors.yaml): QL learning the room with the goal already moved, from
# episode 0. Its final level is the recovery level of the goal changes in
# `dynrl plot results/detectors --control ... --control results/closed_goal`.
# 20 runs of 5000 episodes.
#
#   dynrl sweep --config configs/sweeps/closed_goal.yaml   # -> results/closed_goal/
name: closed_goal
base: ../pd.yaml
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  agent.method: QL
  change.kind: goal
  change.start_episode: 0

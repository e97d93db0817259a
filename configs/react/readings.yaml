# Readings of the paper not yet tried, each one departure from the paper's PD (and,
# where it changes Q-learning itself, from QL too):
#   nats, bits:    the detector fed the entropy in nats (natural log, unnormalised) or
#                  bits, theta_M kept at 0.01 (0.0048 or 0.0033 on the normalised scale)
#   bootstrap_*:   eq. 1 read literally at the goal: the target bootstraps from the goal
#                  cell's Q-values, which stay at Q0
#   walls_*:       layouts/internal_walls.yaml, two fixed internal walls besides the
#                  changing one
# 6 variants x 2 starts x 20 seeds = 240 runs of 2500 episodes; the default PD and QL
# are in reactions.yaml (variant paper) and baselines.yaml (variant ql).
#
#   dynrl sweep --config configs/react/readings.yaml      # -> results/react-readings/
name: react-readings
base: ../pd.yaml
variants:
  nats: {detector.entropy: nats}
  bits: {detector.entropy: bits}
  bootstrap_pd: {agent.goal_target: bootstrap}
  bootstrap_ql: {agent.method: QL, agent.goal_target: bootstrap}
  walls_pd: {world.layout: layouts/internal_walls.yaml}
  walls_ql: {agent.method: QL, world.layout: layouts/internal_walls.yaml}
grid:
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500

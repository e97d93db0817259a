# Readings of the paper not yet tried, each one departure from the paper's PD, each
# with its own QL (grid agent.method), so that `dynrl findings` compares like with like:
#   nats, bits:  the detector fed the entropy in nats (natural log, unnormalised) or
#                bits, theta_M kept at 0.01 (0.0048 or 0.0033 on the normalised scale);
#                QL reads no detector setting, so their QL runs are the default QL's
#                (the sweep computes them once)
#   bootstrap:   eq. 1 read literally at the goal: the target bootstraps from the goal
#                cell's Q-values, which stay at Q0 (PD and QL)
#   walls:       layouts/internal_walls.yaml, two fixed internal walls besides the
#                changing one (PD and QL)
# 4 variants x 2 methods x 2 starts x 20 seeds = 320 runs of 2500 episodes (280
# computed: nats' and bits' QL runs are one computation).
#
#   dynrl sweep --config configs/react/readings.yaml      # -> results/react-readings/
#   dynrl findings results/react-readings
name: react-readings
base: ../pd.yaml
variants:
  nats: {detector.entropy: nats}
  bits: {detector.entropy: bits}
  bootstrap: {agent.goal_target: bootstrap}
  walls: {world.layout: layouts/internal_walls.yaml}
grid:
  agent.method: [PD, QL]
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500

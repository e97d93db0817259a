# Sensitivity of PD to its two detection thresholds: the minimum MACD rise theta_M
# and the sampling interval theta_t, with the change starting late (episode 1500).
# 3 x 3 grid points x 20 seeds = 180 runs.
#
#   dynrl sweep --config configs/sweeps/sensitivity.yaml   # -> results/sensitivity/
name: sensitivity
base: ../pd.yaml
grid:
  detector.theta_m: [0.005, 0.01, 0.02]
  detector.theta_t: [3, 5, 8]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  agent.method: PD
  change.kind: extend
  change.start_episode: 1500

# Plain Q-learning with Boltzmann selection (QL), no detector.
# The detector section is ignored by method QL.
# 20 runs (seeds 0..19) of 5000 episodes; the wall starts extending at episode 1500.
name: ql
episodes: 5000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
max_steps: 20000
agent:
  method: QL
  alpha: 0.1
  tau: 0.1
  gamma: 0.9
  q_init: 5.0
detector:
  theta_t: 5
  theta_m: 0.01
  ema_short: 12
  ema_long: 26
  signal: 9
change:
  kind: extend
  start_episode: 1500
  duration_episodes: 175
world:
  layout: layouts/paper.yaml
  heading_noise_rad: 0.1

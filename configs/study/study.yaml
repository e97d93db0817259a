# The fidelity study (docs/fidelity.md): the paper's experiment under each single departure from
# the defaults, one option or one layout at a time. Every variant runs QL and PD with the
# change at 50, 500 and 1500 (20 seeds); configs/study/control.yaml runs the same
# variants without a change. `dynrl findings results/study results/study-control`
# turns both into the findings matrix (docs/fidelity.md).
# 15 variants x 2 methods x 3 starts x 20 seeds = 1800 runs.
name: study
base: ../pd.yaml
variants:
  default: {}
  sample_all: {detector.sample: all}
  feed_mean: {detector.feed: mean}
  signal_ema: {detector.signal_kind: ema}
  reset_history: {detector.reset_history: true}
  reset_incoming: {detector.reset_target: state_and_incoming}
  layout_narrow_left: {world.layout: layouts/narrow_left.yaml}
  layout_two_walls: {world.layout: layouts/two_walls.yaml}
  layout_low_wall: {world.layout: layouts/low_wall.yaml}
  layout_corridors: {world.layout: layouts/corridors.yaml}
  noise_0.05: {world.heading_noise_rad: 0.05}
  noise_0.2: {world.heading_noise_rad: 0.2}
  tau_0.05: {agent.tau: 0.05}
  tau_0.2: {agent.tau: 0.2}
  theta_m_0.005: {detector.theta_m: 0.005}
grid:
  agent.method: [QL, PD]
  change.start_episode: [50, 500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]

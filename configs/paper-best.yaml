# NOT the paper's defaults, and NOT a best reading (the file keeps its old name so that
# earlier commands still run): the single departure from them that ranked first in an
# earlier fidelity study on seeds 0-19, by a tie-break that Holm's adjustment removes:
# MACD's signal an exponential moving average (trading practice) instead of our reading
# of "a moving average", the simple mean of the last 9 MACD values. Re-run on the fresh
# seeds 20-39 (configs/confirm/, `make confirm`) it was not confirmed: only finding 4
# holds, and findings 2 and 5 are contradicted (docs/fidelity.md).
# Everything else is configs/pd.yaml.
#
#   dynrl run --config configs/paper-best.yaml
name: paper-best
episodes: 5000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
max_steps: 20000
agent: {method: PD, alpha: 0.1, tau: 0.1, gamma: 0.9, q_init: 5.0}
detector: {theta_t: 5, theta_m: 0.01, ema_short: 12, ema_long: 26, signal: 9, signal_kind: ema}
change: {kind: extend, start_episode: 1500, duration_episodes: 175}
world:
  layout: layouts/paper.yaml

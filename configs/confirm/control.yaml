# The no-change control of configs/confirm/paper-best.yaml: seeds 20-39, the wall never
# moving, QL and PD with MACD's signal an EMA. 40 runs of 5000 episodes.
name: confirm-control
base: ../pd.yaml
grid:
  agent.method: [QL, PD]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 5000
  detector.signal_kind: ema
  change.kind: none

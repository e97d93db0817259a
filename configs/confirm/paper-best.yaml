# Confirmation of configs/paper-best.yaml on fresh seeds: the fidelity study picked its
# reading (MACD's signal an exponential moving average) as the best of 15 on seeds 0-19,
# by a tie-break that Holm's adjustment removes. The same experiment on seeds 20-39,
# which took no part in the choice, says whether its findings replicate:
#
#   dynrl sweep --config configs/confirm/paper-best.yaml --out results/confirm
#   dynrl sweep --config configs/confirm/control.yaml --out results/confirm-control
#   dynrl findings results/confirm results/confirm-control --out docs/figures/fidelity/confirm.csv
#
# QL and PD (signal_kind: ema), the change at 50, 500 and 1500, 20 seeds = 120 runs.
name: confirm
base: ../pd.yaml
grid:
  agent.method: [QL, PD]
  change.start_episode: [50, 500, 1500]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 5000
  detector.signal_kind: ema

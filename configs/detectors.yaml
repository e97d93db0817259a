# Beyond the paper: the paper's entropy-MACD detector against rival change
# detectors on the same entropy signal, two baselines that bound them, and no detector,
# on three kinds of change, each starting early, in the middle and late.
#   none:         plain Q-learning (QL)
#   macd:         the paper's detector (PD)
#   page_hinkley: Page-Hinkley test on each state's entropy samples
#   adwin:        ADWIN on each state's entropy samples
#   oracle:       resets the states the change affects, at closure: the first episode whose
#                 shortest path for the disc differs from the pre-change one (upper bound)
#   periodic:     resets every state every 500 episodes (knows nothing; lower bound)
# 6 detectors x 3 kinds x 3 starts x 20 seeds = 1080 runs of 5000 episodes.
#
#   dynrl sweep --config configs/detectors.yaml          # -> results/detectors/
name: detectors
base: pd.yaml
variants:
  none: {agent.method: QL}
  macd: {agent.method: PD, detector.kind: macd}
  page_hinkley: {agent.method: PD, detector.kind: page_hinkley}
  adwin: {agent.method: PD, detector.kind: adwin}
  oracle: {agent.method: PD, detector.kind: oracle, detector.oracle_at: closure}
  periodic: {agent.method: PD, detector.kind: periodic}
grid:
  change.kind: [extend, abrupt, goal]
  change.start_episode: [50, 500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]

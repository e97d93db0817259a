# The same task without a change (the wall never moves): the reference for the
# paper's classification (learning phases) and for its finding 5 (PD's detections
# grow again late in learning). QL and PD, 20 seeds each = 40 runs.
#
#   dynrl sweep --config configs/sweeps/no_change.yaml     # -> results/no_change/
name: no_change
base: ../pd.yaml
grid:
  agent.method: [QL, PD]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  change.kind: none

# The no-change twin of claim.yaml: its triggered rows in a room that never changes, 5000
# episodes (the static duty cycle is read on episodes 1000-5000). QL never plans and Dyna-Q
# always does, so their twins are not run.
#
#   dynrl sweep --config configs/react/triggers/claim_static.yaml   # -> results/triggers-claim-static/
name: triggers-claim-static
base: ../../pd.yaml
variants:
  model_none: {detector.kind: model, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_model: {detector.kind: random, detector.rate: 0.0019, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
grid:
  change.kind: [none]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 5000

# The part of frontier.yaml that the claims of docs/beyond.md need, run on fresh seeds:
# QL, Dyna-Q with k in {2, 5, 10, 15, 20}, the detector row chosen on the tuning seeds
# (the model detector opening a window of 100 episodes of 20 planning updates per step,
# reset none) and the random trigger matched to its duty cycle (0.175 of the episodes on
# seeds 0-3 of tune.yaml: rate 0.0019). Its no-change twin: claim_static.yaml.
#
#   dynrl sweep --config configs/react/triggers/claim.yaml          # -> results/triggers-claim/
#   dynrl sweep --config configs/react/triggers/claim_static.yaml   # -> results/triggers-claim-static/
#   python docs/scripts/trigger_study.py --frontier results/triggers-claim \
#       --static results/triggers-claim-static
name: triggers-claim
base: ../../pd.yaml
variants:
  ql: {agent.method: QL}
  dynaq2: {agent.method: DynaQ, agent.planning_steps: 2}
  dynaq5: {agent.method: DynaQ, agent.planning_steps: 5}
  dynaq10: {agent.method: DynaQ, agent.planning_steps: 10}
  dynaq15: {agent.method: DynaQ, agent.planning_steps: 15}
  dynaq20: {agent.method: DynaQ, agent.planning_steps: 20}
  model_none: {detector.kind: model, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_model: {detector.kind: random, detector.rate: 0.0019, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
grid:
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 2500

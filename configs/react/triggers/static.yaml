# The no-change twin of frontier.yaml: every row in a room that never changes, 5000
# episodes, the same seeds. What a trigger plans here is waste: the issue's goal allows
# planning in at most 10 % of episodes 1000-5000 (the trigger_study.py column "static duty").
# The oracle rows never fire here (nothing changes), and tes_plan neither.
#
#   dynrl sweep --config configs/react/triggers/static.yaml     # -> results/triggers-static/
name: triggers-static
base: ../../pd.yaml
variants:
  ql: {agent.method: QL}
  dynaq2: {agent.method: DynaQ, agent.planning_steps: 2}
  dynaq5: {agent.method: DynaQ, agent.planning_steps: 5}
  dynaq10: {agent.method: DynaQ, agent.planning_steps: 10}
  dynaq15: {agent.method: DynaQ, agent.planning_steps: 15}
  dynaq20: {agent.method: DynaQ, agent.planning_steps: 20}
  tes_plan: {detector.kind: oracle, detector.oracle_at: start, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 5000}
  oracle_long: {detector.kind: oracle, detector.oracle_at: closure, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 1000}
  oracle_short: {detector.kind: oracle, detector.oracle_at: closure, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_0.001: {detector.kind: random, detector.rate: 0.001, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_0.003: {detector.kind: random, detector.rate: 0.003, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_0.01: {detector.kind: random, detector.rate: 0.01, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_0.03: {detector.kind: random, detector.rate: 0.03, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_ph: {detector.kind: random, detector.rate: 0.0067, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_adwin: {detector.kind: random, detector.rate: 0.0024, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_macd: {detector.kind: random, detector.rate: 0.0098, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  random_model: {detector.kind: random, detector.rate: 0.0019, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  periodic: {detector.kind: periodic, detector.period_episodes: 400, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  ph_none: {detector.kind: page_hinkley, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  ph_mean: {detector.kind: page_hinkley, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_none: {detector.kind: adwin, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_mean: {detector.kind: adwin, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_none: {detector.kind: macd, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_mean: {detector.kind: macd, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  model_none: {detector.kind: model, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  model_w20: {detector.kind: model, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 20}
  model_ps: {detector.kind: model, reaction.reset: none, reaction.replan_steps: 2000}
grid:
  change.kind: [none]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 5000

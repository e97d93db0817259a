# The no-change twin of tune.yaml (seeds 0-19, 3000 episodes: the static duty cycle
# read on episodes 1000-3000).
#
#   dynrl sweep --config configs/react/triggers/tune_static.yaml # -> results/triggers-tune-static/
name: triggers-tune-static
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
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 3000

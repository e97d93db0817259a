# The rows of frontier.yaml that claim.yaml does not have (the entropy detectors, the
# oracle, planning from t_ES, the random and periodic triggers, the model detector's
# other variants), for the frontier on fresh seeds; its no-change twin for the entropy
# detectors: rest_static.yaml. The study ran it on seeds 20-24 (--set).
#
#   dynrl sweep --config configs/react/triggers/rest.yaml --set 'seeds=[20,21,22,23,24]'
name: triggers-rest
base: ../../pd.yaml
variants:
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
  periodic: {detector.kind: periodic, detector.period_episodes: 400, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  ph_none: {detector.kind: page_hinkley, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  ph_mean: {detector.kind: page_hinkley, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_none: {detector.kind: adwin, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_mean: {detector.kind: adwin, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_none: {detector.kind: macd, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_mean: {detector.kind: macd, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  model_w20: {detector.kind: model, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 20}
  model_ps: {detector.kind: model, reaction.reset: none, reaction.replan_steps: 2000}
grid:
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 2500

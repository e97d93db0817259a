# Does detection earn its keep? The compute-accounted study of triggers (docs/beyond.md).
# Every row is Q-learning plus, at most, Dyna-Q planning (20 updates from the tabular
# model after every real step) switched on by a trigger for a window of episodes; what
# differs is what triggers it, and when. The x axis of the frontier is the planning
# updates a row spends (the plan_updates column), the y axis its post-change excess.
#   ql:                   plain Q-learning, the reference of every ratio
#   dynaq2 ... dynaq20:   Dyna-Q, k planning updates after every step, always on
#   tes_plan:             planning switched on at t_ES for the rest of the run, no detector
#                         (the oracle at the change start, reset none)
#   oracle_long, _short:  the oracle at closure (the first episode whose shortest path
#                         differs) opening a window of 1000 or 100 episodes, reset none
#   random_R:             a window of 100 episodes opened at the start of an episode with
#                         probability R (its own seeded stream), reset none
#   random_ph, _adwin, _macd, _model: the same at the rate matched to that detector's
#                         duty cycle (the share of episodes it plans in), measured on the
#                         tuning seeds 0-19 (docs/beyond.md)
#   periodic:             a window of 100 episodes every 400 episodes, reset none
#   ph_, adwin_, macd_ none / mean: the entropy detectors' windows of 100 episodes, each
#                         detection re-opening it, Q(s, .) kept (none) or reset to its mean
#   model_none:           the model detector (a real step contradicts the tabular model's
#                         outcome counts of its pair, a CUSUM per pair): window of 100
#   model_w20:            the same with a window of 20 episodes (closes soon after the
#                         contradictions subside)
#   model_ps:             the model detector with prioritised sweeping from the detected
#                         state (2000 updates per detection) instead of a global window
# Conditions: the wall extends or the goal moves, at t_ES = 500 or 1500; 2500 episodes.
# The claims use seeds 20-39; seeds 0-19 chose the settings (--set seeds=[0, ..., 19]).
# Its no-change twin: static.yaml.
#
#   dynrl sweep --config configs/react/triggers/frontier.yaml   # -> results/triggers-frontier/
#   dynrl sweep --config configs/react/triggers/static.yaml     # -> results/triggers-static/
#   python docs/scripts/trigger_study.py                        # the frontier table, tests, figure
name: triggers-frontier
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
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 2500

# A short sweep touching every method, detector, reaction and change kind.
# Refactors that must not change results are checked by running it before and after and
# comparing the records and snapshots bit for bit (`python docs/scripts/compare_results.py A B`).
name: check
base: ../pd.yaml
seeds: [0, 1]
set:
  episodes: 150
  change.start_episode: 60
  change.duration_episodes: 30
  change.hold_episodes: 20
variants:
  ql: {agent.method: QL}
  dynaq: {agent.method: DynaQ, agent.planning_steps: 5}
  dynaqplus: {agent.method: DynaQPlus, agent.planning_steps: 5, agent.kappa: 0.001}
  macd: {detector.kind: macd}
  macd_all_ema: {detector.kind: macd, detector.sample: all, detector.signal_kind: ema, detector.feed: mean, detector.reset_target: state_and_incoming, detector.entropy: nats}
  page_hinkley: {detector.kind: page_hinkley}
  adwin: {detector.kind: adwin}
  oracle_closure: {detector.kind: oracle, detector.oracle_at: closure}
  oracle_start: {detector.kind: oracle, detector.oracle_at: start}
  periodic: {detector.kind: periodic}
  ph_zero_radius: {detector.kind: page_hinkley, reaction.reset: zero, reaction.scope: radius, reaction.radius: 1}
  ph_min_greedy_in: {detector.kind: page_hinkley, reaction.reset: min, reaction.scope: greedy_in}
  ph_boost: {detector.kind: page_hinkley, reaction.boost_tau: 0.5, reaction.duration: 5}
  ph_bonus: {detector.kind: page_hinkley, reaction.bonus_kappa: 0.01, reaction.duration_unit: episodes}
  ph_replan: {detector.kind: page_hinkley, reaction.replan_steps: 200}
  ph_plan: {detector.kind: page_hinkley, reaction.plan_steps: 5, reaction.plan_episodes: 20}
  bootstrap_goal: {agent.goal_target: bootstrap}
grid:
  change.kind: [extend, abrupt, retract, goal, none]

# The entropy detectors' rows of rest.yaml in a room that never changes, 5000 episodes:
# how much they plan when nothing changes. The study ran it on seeds 20-24 (--set).
#
#   dynrl sweep --config configs/react/triggers/rest_static.yaml --set 'seeds=[20,21,22,23,24]'
name: triggers-rest-static
base: ../../pd.yaml
variants:
  ph_none: {detector.kind: page_hinkley, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  ph_mean: {detector.kind: page_hinkley, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_none: {detector.kind: adwin, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  adwin_mean: {detector.kind: adwin, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_none: {detector.kind: macd, reaction.reset: none, reaction.plan_steps: 20, reaction.plan_episodes: 100}
  macd_mean: {detector.kind: macd, reaction.reset: mean, reaction.plan_steps: 20, reaction.plan_episodes: 100}
grid:
  change.kind: [none]
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
set:
  episodes: 5000

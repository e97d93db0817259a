# OURS, NOT THE PAPER'S: the detection-triggered planning of the trigger study
# (docs/beyond.md, configs/react/triggers/). The detector is the model detector: the
# tabular model counts each (cell, action)'s outcomes over the real steps only, and a
# pair whose outcome keeps being one the model gave under 5 % of its tries (a CUSUM of
# such surprises reaching 4, after at least 50 tries) is a detection in its cell. A
# detection opens a window of Dyna-Q planning (20 updates from the model after every
# real step) for the rest of its episode and 100 more, each detection re-opening it;
# Q-values are not reset. Planning cannot fool this detector (it never reads Q), so in a
# room that does not change it plans in about 2 % of episodes after the first 1000.
# Settings chosen on seeds 0-3; the claims of docs/beyond.md are on seeds 20 and up.
# 20 runs (seeds 0..19) of 2500 episodes; the wall starts extending at episode 1500.
name: react
episodes: 2500
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
max_steps: 20000
agent:
  method: PD
  alpha: 0.1
  tau: 0.1
  gamma: 0.9
  q_init: 5.0
detector:
  kind: model
  model:
    min_count: 50
    rare: 0.05
    drift: 0.5
    threshold: 4.0
reaction:
  reset: none
  plan_steps: 20
  plan_episodes: 100
change:
  kind: extend
  start_episode: 1500
  duration_episodes: 175
world:
  layout: layouts/paper.yaml
  heading_noise_rad: 0.1

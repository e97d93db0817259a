# OURS, NOT THE PAPER'S: the best detector and reaction we found (docs/beyond.md).
# Page-Hinkley on each state's entropy samples (instead of the paper's entropy-MACD)
# and, on a detection, the paper's reset of Q(s, .) to its mean plus Dyna-Q planning:
# 20 updates from a tabular model of the transitions seen after every real step, from
# the detection to the end of the 100 episodes after it (a later detection re-opens
# it). Before any detection it is Q-learning, like the paper's PD.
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
  kind: page_hinkley
reaction:
  reset: mean
  plan_steps: 20
  plan_episodes: 100
change:
  kind: extend
  start_episode: 1500
  duration_episodes: 175
world:
  layout: layouts/paper.yaml
  heading_noise_rad: 0.1

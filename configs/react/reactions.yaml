# Beyond the paper: which reaction makes detection pay off? Real detectors (the paper's
# entropy-MACD and Page-Hinkley on the same entropy samples) crossed with reactions to
# a detection, on two kinds of change (the wall extends; the goal moves), early and
# late in learning. Runs end 1000 episodes after the late change (t_ES + 1000).
#   paper:  Q(s, .) to its mean in the detected state (the paper's reaction)
#   zero:   Q(s, .) to 0 in the detected state
#   r1min:  Q(s, .) to its minimum in the detected state and its 8 neighbours
#   replan: the paper's reset, then 2000 prioritised-sweeping updates from a tabular
#           model, from the pairs leading into the detected state
#   plan5:  the paper's reset, and Dyna-Q's planning (5 updates from the tabular model
#           after every step) from the detection to the end of 100 more episodes
#   plan20: the same with 20 planning updates per step
# 6 reactions x 2 detectors x 2 kinds x 2 starts x 20 seeds = 960 runs of 2500 episodes.
# Their QL, Dyna-Q and Dyna-Q+ references: baselines.yaml; their upper bounds: oracle.yaml.
#
#   dynrl sweep --config configs/react/reactions.yaml     # -> results/react-reactions/
name: react-reactions
base: ../pd.yaml
variants:
  paper: {}
  zero: {reaction.reset: zero}
  r1min: {reaction.reset: min, reaction.scope: radius, reaction.radius: 1}
  replan: {reaction.replan_steps: 2000}
  plan5: {reaction.plan_steps: 5, reaction.plan_episodes: 100}
  plan20: {reaction.plan_steps: 20, reaction.plan_episodes: 100}
grid:
  detector.kind: [macd, page_hinkley]
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500

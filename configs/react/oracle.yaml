# The upper bound of every reaction in reactions.yaml: the same reaction, fired by an
# oracle in exactly the states the change affects, at the first episode whose shortest
# path differs from the pre-change one (detector.oracle_at: closure), instead of by a
# detector. The gap between a reaction here and in reactions.yaml is what its detector
# costs; a reaction that does not help here cannot help with any detector.
# 6 reactions x 2 kinds x 2 starts x 20 seeds = 480 runs of 2500 episodes.
#
#   dynrl sweep --config configs/react/oracle.yaml        # -> results/react-oracle/
name: react-oracle
base: ../pd.yaml
variants:
  paper: {}
  zero: {reaction.reset: zero}
  r1min: {reaction.reset: min, reaction.scope: radius, reaction.radius: 1}
  replan: {reaction.replan_steps: 2000}
  plan5: {reaction.plan_steps: 5, reaction.plan_episodes: 100}
  plan20: {reaction.plan_steps: 20, reaction.plan_episodes: 100}
grid:
  change.kind: [extend, goal]
  change.start_episode: [500, 1500]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set:
  episodes: 2500
  detector.kind: oracle
  detector.oracle_at: closure

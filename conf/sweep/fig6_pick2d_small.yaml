# @package _global_
# fig6_pick2d reduced to finish on a 2-core machine: one seed, 10 minutes a job, 20 problems per snapshot.
#   python run.py -m +sweep=fig6_pick2d_small
defaults:
  - fig6_pick2d
hydra:
  sweeper:
    params:
      seed: 0
      budget.minutes: 10
      train.snapshot_every_s: 150
      eval.problems: 20
  sweep:
    dir: multirun/fig6_pick2d_small

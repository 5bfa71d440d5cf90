# @package _global_
# fig18_part2 reduced to finish on a 2-core machine: one seed, 5 minutes a job, 20 problems per snapshot.
#   SMALL=1 sweeps/fig18_part2.sh out/fig18_small
defaults:
  - fig18_part2
hydra:
  sweeper:
    params:
      seed: 0
      budget.minutes: 5
      train.snapshot_every_s: 75
      eval.problems: 20
  sweep:
    dir: multirun/fig18_part2_small

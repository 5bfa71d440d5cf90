# @package _global_
# fig8_robosuite_feedback reduced to finish on a 2-core machine: one seed, 15 minutes a job, 20 problems per snapshot.
#   python run.py -m +sweep=fig8_robosuite_feedback_small
defaults:
  - fig8_robosuite_feedback
hydra:
  sweeper:
    params:
      seed: 0
      budget.minutes: 15
      train.snapshot_every_s: 300
      eval.problems: 20
  sweep:
    dir: multirun/fig8_robosuite_feedback_small

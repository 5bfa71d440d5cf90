# @package _global_
# The report's Figure 18 (Part 2) on 2-object pick2d, scripted labeller: none / offline / online / online_classifier,
# seeds 0 and 1, 20 minutes each; every job then evaluates its snapshots (RUN/progress.json).
#   sweeps/fig18_part2.sh out/fig18          (the offline labels first, then this sweep, then the figure)
hydra:
  sweeper:
    params:
      +experiment: pick2d_part2
      part2: none,offline,online,online_classifier
      seed: 0,1
      budget.minutes: 20
      train.snapshot_every_s: 300
      eval.after_training: true
      eval.problems: 50
  sweep:
    dir: multirun/fig18_part2

# @package _global_
# The report's Figures 8-10 on robosuite cereal: feedback none / motion / task / full of robosuite_1obj under the
# same 40 minutes, seeds 0 and 1; each job then evaluates its snapshots (RUN/progress.json).
#   python run.py -m +sweep=fig8_robosuite_feedback
#   python -m tamp_ocp.report multirun/fig8_robosuite_feedback --by feedback.name --out docs/figures/fig8_robosuite
hydra:
  sweeper:
    params:
      +experiment: robosuite_1obj
      feedback: none,motion,task,full
      seed: 0,1
      budget.minutes: 40
      train.snapshot_every_s: 600
      eval.after_training: true
      eval.problems: 100
  sweep:
    dir: multirun/fig8_robosuite_feedback

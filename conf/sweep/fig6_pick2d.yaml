# @package _global_
# The report's Figures 6-7 on 1-object pick2d: the hierarchical policy (pick2d_1obj) against the flat baseline and
# PPO under the same hour, seeds 0 and 1; each job then evaluates its snapshots (RUN/progress.json).
#   python run.py -m +sweep=fig6_pick2d
#   python -m tamp_ocp.report multirun/fig6_pick2d --by policy.name --out docs/figures/fig6_pick2d
hydra:
  sweeper:
    params:
      +experiment: pick2d_1obj,pick2d_flat,pick2d_ppo
      seed: 0,1
      budget.minutes: 60
      train.snapshot_every_s: 900
      eval.after_training: true
      eval.problems: 200
  sweep:
    dir: multirun/fig6_pick2d

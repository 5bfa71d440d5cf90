# @package _global_
# 2-object pick2d, one hour of full feedback on Ray with ensembles of two: docs/results.md#pick2d-2-objects-pick2d_2obj
#   python run.py +experiment=pick2d_2obj hydra.run.dir=out/t2
defaults:
  - override /feedback: full
  - override /runtime: ray
domain:
  n_objects: 2
  ocp: {d_safe: 0.25}
  plan_order: unblocked_legs
policy: {task_lr: 1.0e-3, task_members: 2, motion_members: 2}
runtime: {num_cpus: 3, trainer_niceness: 5}
budget: {minutes: 60}
train:
  snapshot_every_s: 900
  extensions:
    recovery_pushes: 1
    planner_labels: true
    planner_label_ties: planner
    q_task_ties: newest
    shove_tolerance: 0.2
    ema_decay: 0.999

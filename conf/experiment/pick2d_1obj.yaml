# @package _global_
# 1-object pick2d, one hour of full feedback on Ray: docs/results.md#pick2d-1-object
#   python run.py +experiment=pick2d_1obj hydra.run.dir=out/t1
defaults:
  - override /feedback: full
  - override /runtime: ray
domain: {n_objects: 1}
policy: {task_lr: 1.0e-3}
runtime: {num_cpus: 3}
budget: {minutes: 60}
train:
  snapshot_every_s: 900
  extensions: {recovery_pushes: 1, planner_labels: true, ema_decay: 0.999}

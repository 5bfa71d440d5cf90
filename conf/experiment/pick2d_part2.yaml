# @package _global_
# Part 2 (the report's Figure 18) on 2-object pick2d: full feedback, inline, the scripted labeller playing the person.
# part2 picks the variant; sweeps/fig18_part2.sh runs none / offline / online / online_classifier side by side.
#   python run.py +experiment=pick2d_part2 part2=online_classifier hydra.run.dir=out/p2c
defaults:
  - override /feedback: full
domain: {n_objects: 2}
policy: {task_lr: 1.0e-3}
part2: {labeller: scripted}
budget: {minutes: 20}
train:
  snapshot_every_s: 300
  extensions: {recovery_pushes: 1, planner_labels: true, ema_decay: 0.999}

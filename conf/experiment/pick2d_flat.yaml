# @package _global_
# The flat baseline on pick2d (docs/results.md#the-flat-baseline): no feedback, Ray, weight averaging
#   python run.py +experiment=pick2d_flat domain.n_objects=2 hydra.run.dir=out/f2
defaults:
  - override /policy: flat
  - override /runtime: ray
domain: {n_objects: 1}
runtime: {num_cpus: 3}
budget: {minutes: 60}
train:
  snapshot_every_s: 900
  extensions: {ema_decay: 0.999}

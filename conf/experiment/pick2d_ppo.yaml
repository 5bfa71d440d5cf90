# @package _global_
# The PPO baseline on pick2d (docs/results.md#the-ppo-baseline): Stable Baselines 3's defaults, two environments
#   python run.py +experiment=pick2d_ppo domain.n_objects=2 hydra.run.dir=out/ppo2
defaults:
  - override /policy: ppo
domain: {n_objects: 1}
budget: {minutes: 60}
train: {snapshot_every_s: 900}

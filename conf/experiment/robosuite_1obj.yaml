# @package _global_
# robosuite PickPlace, cereal, full feedback (the learned policy alone does not solve it yet: docs/results.md#robosuite-learning)
#   python run.py +experiment=robosuite_1obj hydra.run.dir=out/rs1
defaults:
  - override /domain: robosuite
  - override /feedback: full
domain: {n_objects: 1}
budget: {minutes: 40}
train:
  extensions: {recovery_pushes: 1}

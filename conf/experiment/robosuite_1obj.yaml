# @package _global_
# robosuite PickPlace, cereal, full feedback, 40 minutes inline, the expert's executions perturbed (docs/results.md#robosuite-learning)
#   python run.py +experiment=robosuite_1obj hydra.run.dir=out/rs1
defaults:
  - override /domain: robosuite
  - override /feedback: full
domain: {n_objects: 1}
budget: {minutes: 40}
train:
  extensions: {recovery_pushes: 1, execution_noise: 0.3}

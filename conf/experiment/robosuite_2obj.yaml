# @package _global_
# robosuite PickPlace, cereal and milk, full feedback, inline, the expert's executions perturbed, ready's yaw clause
# relaxed to π/4 (measured against the default side by side: docs/results.md#robosuite-learning)
#   python run.py +experiment=robosuite_2obj hydra.run.dir=out/rs2
defaults:
  - robosuite_1obj
domain: {n_objects: 2, ready_yaw: 0.785}
rollouts: {max_steps: 600}  # 300 control steps per object, as on 1 object
eval: {max_steps: 600}
budget: {minutes: 95}

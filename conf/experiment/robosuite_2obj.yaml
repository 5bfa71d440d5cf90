# @package _global_
# robosuite PickPlace, cereal and milk, full feedback, inline, the expert's executions perturbed, ready's yaw clause
# relaxed to π/4 (docs/results.md#robosuite-learning: 56 % against 12 % at the default 0.15 rad, side by side)
#   python run.py +experiment=robosuite_2obj hydra.run.dir=out/rs2
defaults:
  - robosuite_1obj
domain: {n_objects: 2, ready_yaw: 0.785}
rollouts: {max_steps: 600}  # 300 control steps per object, as on 1 object
eval: {max_steps: 600}
budget: {minutes: 95}

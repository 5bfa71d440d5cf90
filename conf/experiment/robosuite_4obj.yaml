# @package _global_
# robosuite PickPlace, cereal, milk, bread and can, full feedback on Ray
#   python run.py +experiment=robosuite_4obj hydra.run.dir=out/rs4
defaults:
  - robosuite_1obj
  - override /runtime: ray
domain: {n_objects: 4}
rollouts: {max_steps: 1200}  # 300 control steps per object, as on 1 object
eval: {max_steps: 1200}
budget: {minutes: 120}

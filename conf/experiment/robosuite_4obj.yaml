# @package _global_
# robosuite PickPlace, cereal, milk, bread and can, full feedback on Ray, ready's yaw clause relaxed as on 2 objects
#   python run.py +experiment=robosuite_4obj hydra.run.dir=out/rs4
defaults:
  - robosuite_2obj
  - override /runtime: ray
domain: {n_objects: 4}
rollouts: {max_steps: 1200}  # 300 control steps per object, as on 1 object
eval: {max_steps: 1200}
budget: {minutes: 120}

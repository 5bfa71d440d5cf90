# @package _global_
# 5-object pick2d with the 2-object hour's settings (not measured yet; chain runs with resume=RUN_DIR)
#   python run.py +experiment=pick2d_5obj hydra.run.dir=out/t5
defaults:
  - pick2d_2obj
domain: {n_objects: 5}

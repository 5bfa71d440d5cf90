# python run.py: the embedded default, one minute of the learning loop on 1-object pick2d in the inline runtime.
# Every key, its default and its check: tamp_ocp/schema.py. Named, reproducible runs: conf/experiment/.
defaults:
  - base_config
  - domain: pick2d
  - planner: fast_downward
  - ocp: sqp
  - feedback: none
  - part2: none
  - policy: hierarchical
  - runtime: inline
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false

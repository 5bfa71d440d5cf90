# python run.py                      -> the embedded default: TAMP expert on one 1-object pick2d problem
# python run.py mode=plan domain.n_objects=2 seed=3 hydra.run.dir=out/p2
defaults:
  - domain: pick2d
  - planner: fast_downward
  - ocp: sqp
  - _self_

mode: plan          # plan: solve one problem with the TAMP expert, execute it, write result.json
seed: 0             # problem seed
tamp:
  max_replans: 5    # replans after failed refinements before giving up

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false

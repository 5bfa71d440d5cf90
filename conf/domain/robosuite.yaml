name: robosuite
n_objects: 1        # 1..4 active objects: cereal, milk, bread, can in that order (1 = PickPlaceCereal)
objects: null       # or an explicit list, e.g. [cereal, milk]
control_dt: 0.05    # s per control step (robosuite's 20 Hz); OCP knots are ocp.knot_steps control steps apart
ocp:
  knot_steps: 3
  d_safe: 0.02      # m, robot (and held object) to bins and other objects
  approach: 0.10    # m above the grasp point where moveto stops
  lift: 0.15        # m lifted after the grasp
# python run.py mode=plan domain=robosuite domain.n_objects=4 seed=0 hydra.run.dir=out/rs4

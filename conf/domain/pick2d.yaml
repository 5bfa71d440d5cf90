name: pick2d
n_objects: 1        # 1..5
control_dt: 0.1     # s per control step = knot spacing of the OCPs
binary_gripper: true  # policies execute the gripper command as its sign (±1), as the planner commands it
predicate_inputs: false  # the task net also sees the predicates' geometric tests on the observation (0/1 inputs)

name: pick2d
n_objects: 1        # 1..5
control_dt: 0.1     # s per control step = knot spacing of the OCPs
ocp:                # the actions' OCP parameters (Pick2DOcpParams in tamp_ocp/domains/pick2d/actions.py)
  d_safe: 0.1       # m, robot (and held object) to walls and the objects not involved (2 objects, Ray, 60 min, the README's
                    # best overrides, on a machine ~2.5x slower than its 94.0 % hour, two pairs side by side: 90.0 and 86.0 %
                    # with 0.25, 83.0 and 86.0 % with 0.1; within the spread of single runs)
  approach: 0.8     # m behind the object where moveto_and_grasp's straight approach starts
  retreat: 1.0      # m backed away after the release
binary_gripper: true  # policies execute the gripper command as its sign (±1), as the planner commands it
predicate_inputs: false  # the task net also sees the predicates' geometric tests on the observation (0/1 inputs); not in
                         # the report (2 objects, Ray, 60 min, task_lr 1e-3, planner labels, ema 0.999, one run each:
                         # 86.5 % with it, 89.5 % without; at 15/30/45 min 67.5/72.0/76.5 % against 59.0/78.5/84.0 %;
                         # adding the shove check and newest-first ties: 94.0 % with it and 94.0 % without)
motion_fine_inputs: null  # stage 2 also sees tanh(entry / scale) of these observation slices, e.g. {lidar: 1.0}; not in the report
                          # (2 objects: refits on one hour's data, three seeds, 71.0–86.5 % with the LIDAR at 1 m, 80.0–82.0 % without)
task_inputs: null  # the observation slices the task net sees raw (null: all of them), e.g. [goal, grip_to_obj, obj_to_targ,
                   # grip_to_targ, heading, gripper] leaves out velocity and lidar, which change with every control: on the
                   # failed episodes of a 2-object hour, putting back the previous step's velocity alone undid most of the
                   # task net's step-to-step switches; the report's task net sees the goal and the displacements only.
                   # Measured (2 objects, Ray, 60 min, the README's best overrides, side by side): 80.0 % without
                   # velocity and lidar, 96.0 % with all slices; the switching moved to the other slices
plan_order: planner  # the order of a task plan's objects: planner (Fast Downward's, nearly always obj0 first) | clear_legs (the
                     # valid order whose straight legs are shortest and keep 1.2 m from the other objects) | unblocked_legs
                     # (the planner's unless another's legs keep the 1.2 m better) | unblocked_object_legs (as
                     # unblocked_legs without the robot → first object leg: the order follows the objects alone); not in the report; see
                     # tamp_ocp/domains/pick2d/plan_order.py (2 objects, Ray, 60 min, the README's best overrides, one
                     # run each: 93.0 % with clear_legs, 94.0 % with unblocked_legs, 94.0 % the evening before with planner;
                     # with train.planner_label_ties=planner: 95.0 % unblocked_legs, 92.5 % unblocked_object_legs)

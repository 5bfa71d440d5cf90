name: hierarchical
separate_motion_nets: null    # null: the domain's choice (Appendix A): one network conditioned on the action for pick2d, one per action for robosuite
                              # (pick2d, refits on one 2-object hour's data, stage 2 seeing the LIDAR, last iterate: one per action 83.5 / 77.5 %, one conditioned 86.5 / 79.0 / 71.0 %)
task_hidden: [96, 96]         # Appendix A, 2d pick-place: task policy 2 × 96
task_members: 1               # > 1: the task net as an ensemble of that many networks, each on its own loss, logits averaged (not in the report)
motion_hidden: [64, 64]       # stage 2: 2 × 64
motion_members: 1             # > 1: stage 2 as an ensemble, each on its own L2 loss, controls averaged (not in the report)
                              # (pick2d, 2 objects, Ray, 60 min, both at 2: 97.5 and 98.0 % in two hours; 94.3 and 97.3 % on 600 validation problems, against 92.8 %)
task_lr: null                 # Adam learning rate; null: Appendix A's 2e-4 (2 objects, Ray, 60 min: 74.5 % with 1e-3,
                              # 70.0 and 76.5 % with 2e-4; a fresh net refitted on a run's data: 83.5 % against 71.0 %)
motion_lr: null

# python run.py                      -> the embedded default: one minute of the learning loop, 1-object pick2d, inline
# python run.py domain=robosuite feedback=full budget.minutes=40     -> learn robosuite PickPlace (cereal)
# python run.py mode=plan domain.n_objects=2 seed=3 hydra.run.dir=out/p2   -> the TAMP expert on one problem
defaults:
  - domain: pick2d
  - planner: fast_downward
  - ocp: sqp
  - feedback: none
  - policy: hierarchical
  - runtime: inline
  - _self_

mode: train         # train: the learning loop | plan: one problem with the TAMP expert | eval: a checkpoint alone
seed: 0             # problem seed
tamp:
  max_replans: 5    # replans after failed refinements before giving up

budget:
  minutes: 1.0      # wall-clock training budget (mode=train)
  iterations: null  # or a number of round-robin iterations
train:
  steps_per_iteration: 40   # gradient steps per trainer per iteration
  task_steps_per_iteration: null   # inline: the task trainer's own count (null: steps_per_iteration); under Ray every
                                   # trainer trains for the whole round (2 objects, 60 min: 46.0 % with 120, 65.0 % with null)
  batch_size: 128
  p_new: 0.5                # probability of a new problem rather than one from Q_task (2 objects, Ray, 60 min, the
                            # README's 94.0 % configuration: 87.5 % with 0.25, one run)
  deviation_weight: 0.1     # weight of ||tau - tau_hat||_A^2 when feedback uses the motion policy
  checkpoint_every_s: 60
  temperature: 1.0          # lambda: task-policy sampling temperature in structured rollouts
  eta: 0.5                  # lambda <- eta * lambda on every rejected proposal
  rollout_max_steps: 300
  rollout_every: 2          # inline: one structured rollout every N iterations (an episode costs about one refinement;
                            # the report ran 10 rollout workers beside 18 motion planners)
  task_mix: {optimal: 1.0, rollout: 1.0}   # D_task sampling weights per source (planner vs structured rollouts)
  negative_weight: 0.1      # weight of the D_neg term in the task loss (1.0 pulled 1-object success from 0.97 to 0.81)
  negative_blame: choice    # choice: a negative lowers the whole rejected choice | culprit: only the heads where it
                            # differs from the action followed (1 object: 96.5 % vs 97.0 %; 2 objects: 11.5 % vs 20.0 %)
  recovery_pushes: 1         # on a failed structured rollout, also push this many states from inside the failed action
                            # to Q_task (after x_prev: the planner then shows recovery from the policy's own states)
  keep_goals: false         # structured rollouts also reject a proposal that would undo a goal atom that holds (e.g.
                            # grasping an object on its own target); not in the report (2 objects, 45 min: 50.0 % with it,
                            # 51.5 % without)
  relabel_detours: false    # a goal-reaching structured rollout labels the steps of a detour (e.g. grasping an object on its
                            # own target, placing it back) with the action it took when it was back where the detour began;
                            # not in the report (its rollout rows taught such loops: 5.3–6.6 % of them after 60-min 2-object
                            # runs, 0.00 % with it; held-out success, Ray, 2 objects, one run each, at 15/30/45/60 min:
                            # 34.5/46.5/52.5/67.5 % with it, 37.5/57.0/66.5/70.0 % without)
  planner_labels: false     # structured rollouts label every step of every episode (reaching the goal or not) with the task
                            # planner's choice at its symbolic state, where it does not agree with the action followed
                            # (DAgger-like; not in the report; see tamp_ocp/workers/planner_labels.py; 2 objects, Ray,
                            # 60 min, task_lr 1e-3, one run each: 75.5 % with it, 74.5 % without; 79.5 % at 45 min)
  planner_label_ties: followed  # where the action followed begins a plan as short as the planner's, its steps keep it
                            # (followed) or keep it only where it is the planner's own first action (planner: the labels a
                            # function of the symbolic state, not of which equal choice the rollout took); see
                            # tamp_ocp/workers/planner_labels.py (2 objects, Ray, 60 min, one run each: 93.0 % with it,
                            # 95.0 % with it and domain.plan_order=unblocked_legs, against 94.0 % for each without)
  planner_label_negatives: keep  # drop: a structured rollout's negative is dropped where the planner labels that step
                            # with the very action it rejects (Alg. 4 rejects a switch to the planner's choice while
                            # the action followed is unfinished); keep: every negative, as the report; see
                            # tamp_ocp/workers/planner_labels.py (2 objects, Ray, 60 min, with ties=planner and
                            # domain.plan_order=unblocked_object_legs, one run each: 89.0 % with drop, 92.5 % with keep)
  free_rollouts: 0.0        # fraction of the structured-rollout episodes run as evaluation runs the policy (argmax at every step,
                            # none of Alg. 4's rules: no negatives, no pushes), their steps labelled by the task planner only
                            # (DAgger on the states the policy alone visits, e.g. switching between objects); needs
                            # planner_labels; counted as free_rollouts / free_rollout_successes; not in the report (2 objects,
                            # Ray, 60 min, one run each: 94.5 % with 0.25, 92.5 % without beside it; docs/learning_pick2d.md)
  dataset_capacity: 200000  # rows per source that D_task, D_motion and D_neg keep (the oldest are overwritten; feedback=none,
                            # 2 objects, Ray: 200k D_motion rows at 54 min); a resume may change it (a smaller one keeps the newest)
  q_task_ties: oldest       # Q_task serves equal priorities oldest | newest first; structured rollouts push ~6x faster than the
                            # planners pop (2 objects, Ray, 60 min: about 4.2k pushes, 0.65k pops), so oldest first plans only the
                            # first minutes' rollout states
  shove_tolerance: null     # structured rollouts: once the objects not held travel more than this (m, fingers open) inside one
                            # action, push the state 5 steps before to Q_task (the planner shows how to go around); not in
                            # the report; null: off (2 objects, Ray, 60 min, with q_task_ties=newest, 0.2 m and the README's
                            # best overrides: 94.0 % against 90.0 % without both; one run each; 0.1 m: 91.0 %, one run that
                            # lost about 10 min of planning to the QP stalls of docs/learning_pick2d.md)
  shove_measure: open_fingers  # what the shove check counts: open_fingers (objects' travel with the fingers open) | unheld
                            # (every object's travel while it is not held: also the other object dragged along by a transfer)
  stall_steps: null         # structured rollouts: once the robot has stayed within 0.1 m (rad) of where it was this many steps
                            # before inside an action whose post-conditions do not hold, push that state to Q_task; not in
                            # the report; null: off (2 objects, Ray, 60 min, one pair: 93.5 % with 20 and shove_measure=unheld,
                            # 94.0 % without both)
  final_fit_minutes: 0.0    # the last N minutes of budget.minutes only train (no planning, no rollouts); not in the report
                            # (2 objects, 60 min: 59.0 % with 10, 41.0 % with 20, 65.0 % with 0; +9 min after the hour: 80.0 %)
  final_fit_fresh_task: false  # the final fit starts the task net again from its initial weights (new Adam state and
                            # average) and fits it on all the data anew; the motion net goes on; not in the report
                            # (2 objects, Ray, 60 min, last 6 fitting: 86.5 % and 82.5 %, the second's net before the
                            # restart, side by side, 80.5 %; last 4, the fit on local copies: 79.5 %, before 80.5 %)
  snapshot_every_s: null    # also keep the policy weights every N s (snapshots/), for bench accel
  ema_decay: null           # every trainer publishes (to the workers, checkpoints, snapshots) a moving average of its weights,
                            # w̄ ← d·w̄ + (1 − d)·w after each step (e.g. 0.999); null: the last iterate; not in the report
                            # (2 objects, Ray, 60 min, task_lr 1e-3, planner labels, one run each: 83.0 % with 0.999, 75.5 %
                            # without; at 15/30/45 min 43.0/57.5/74.5 % against 57.0/59.5/79.5 %)
  lr_decay_start: null      # fraction of the budget (budget.minutes, else budget.iterations) after which every trainer's rate
                            # falls along a half cosine to lr_final_scale times policy.*_lr at the end; null: constant rates
                            # (Appendix A); not in the report (2 objects, Ray, 60 min, niceness 5, d_safe 0.25, one pair:
                            # 93.0 % with 0.5, 94.5 % without)
  lr_final_scale: 0.1
resume: null        # RUN_DIR of a killed run to continue
checkpoint: null    # mode=eval: a run directory or its checkpoint.pt
eval:
  problems: 20
  max_steps: 300
  seed_offset: 1000000   # held-out problem seeds
  switch_margin: 0.0     # nats: the task policy keeps its last choice unless the new argmax is this much more likely
                         # (hysteresis against switching between near-tied objects; tamp_ocp.policy.CommittedChoose); 0: the
                         # report's argmax at every step; not in the report (2 objects, chosen on other seeds: 94.0 % at 1.0
                         # against 93.5 % at 0 for one 60-min checkpoint, +1.2 points on average over seven 60-min comparisons, −4.5
                         # on a 15-min snapshot; docs/learning_pick2d.md)

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false

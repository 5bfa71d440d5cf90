name: ray           # workers as Ray actors; datasets and queues in actors; weights through the object store
address: null       # "auto" joins a running cluster; null starts a local one
num_cpus: null      # local cluster size (null: every core)
task_workers: 1
motion_workers: 1
rollout_workers: 1  # structured rollouts (feedback=task|full)
round_s: 10         # seconds between weight broadcasts (checkpoints: train.checkpoint_every_s)
plans_ahead: 2      # plans per motion worker kept waiting in Q_motion (the task planners pause beyond)
trainer_niceness: 0 # the trainer actors' Unix niceness: > 0 leaves more of a small machine's CPU to the planners
                    # (2 objects, 5: stopped after 17 min, no gain shown against the machine's own variation)

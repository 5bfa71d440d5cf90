name: motion
motion_init: true
structured_rollouts: false

# the report's baseline: random rollout states instead of the structured ones
name: task
motion_init: false
structured_rollouts: true
random: true

name: full
motion_init: true
structured_rollouts: true
random: false

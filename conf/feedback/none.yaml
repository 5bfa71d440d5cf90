# plain behaviour cloning of the planner
name: none
motion_init: false   # initialise the OCP from a motion-policy rollout (+ the deviation cost)
structured_rollouts: false

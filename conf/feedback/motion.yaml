# motion-policy rollouts initialise the OCPs, with the velocity-norm deviation cost
defaults:
  - base_feedback
name: motion

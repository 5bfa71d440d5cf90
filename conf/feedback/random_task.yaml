# the report's baseline: random visited rollout states to Q_task instead of the structured ones
defaults:
  - base_feedback
name: task
random: true

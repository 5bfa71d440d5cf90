# plain behaviour cloning of the planner (tamp_ocp.schema.FeedbackConfig)
defaults:
  - base_feedback

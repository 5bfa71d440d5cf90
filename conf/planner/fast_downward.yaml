# Fast Downward through unified-planning (tamp_ocp.task.FastDownwardPlanner; options: its fields, e.g. search, timeout_s)
defaults:
  - base_planner

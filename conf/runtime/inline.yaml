# every worker in one process, round-robin (tamp_ocp.schema.InlineConfig)
defaults:
  - base_inline

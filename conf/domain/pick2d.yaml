# the pick2d domain: keys and defaults in tamp_ocp.schema.Pick2DConfig
defaults:
  - base_pick2d

# the robosuite domain: keys and defaults in tamp_ocp.schema.RobosuiteConfig
defaults:
  - base_robosuite

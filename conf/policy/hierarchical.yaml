# task policy + motion policy (stage 1 exact selection, stage 2 network): tamp_ocp.schema.PolicyConfig
defaults:
  - base_policy

# workers as Ray actors (tamp_ocp.schema.RayConfig); runtime.address=auto joins a running cluster
defaults:
  - base_ray

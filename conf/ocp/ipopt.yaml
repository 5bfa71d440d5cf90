# sequential convexification of the collisions, IPOPT subproblems (options: tamp_ocp.ocp.IpoptOptions' fields)
defaults:
  - base_ocp
solver: ipopt

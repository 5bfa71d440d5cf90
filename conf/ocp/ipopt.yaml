solver: ipopt       # sequential convexification of collisions, IPOPT subproblems
options:
  max_outer: 20
  trust_radius: 1.0
  penalty: 1000.0
  tolerance: 1.0e-4

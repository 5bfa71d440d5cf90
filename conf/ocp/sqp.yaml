solver: sqp         # trust-region SQP with l1 penalty, qpOASES subproblems
options:
  max_iterations: 60
  trust_radius: 1.0
  penalty: 100.0
  tolerance: 1.0e-4
  qp_solver: qpoases
  max_time_s: 5.0   # wall-clock limit of one solve

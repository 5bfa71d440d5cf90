# trust-region SQP with an l1 penalty, qpOASES subproblems (options: tamp_ocp.ocp.SqpOptions' fields)
defaults:
  - base_ocp
options:
  max_time_s: 5.0   # s, wall-clock limit of one solve

"""OCP builders, importable on their own (robot/ and casadi only; no torch, no simulator).

>>> from tamp_ocp.ocp import TrajectoryProblem, costs, constraints, solve
>>> prob = TrajectoryProblem(robot, horizon=10, dt=0.1)
>>> prob.add_cost("smooth", costs.VelocityNorm(), weight=1.0)
>>> prob.add_constraint("start", constraints.StartState(q0))
>>> sol = solve(prob, solver="sqp", callbacks=[LogIterates()])  # one log record per iterate
"""

from tamp_ocp.ocp import constraints, costs
from tamp_ocp.ocp.problem import TrajectoryProblem
from tamp_ocp.ocp.solution import Solution
from tamp_ocp.ocp.solvers import SOLVERS, IpoptOptions, Iterate, LogIterates, RecordIterates, SqpOptions, solve

__all__ = ["TrajectoryProblem", "Solution", "solve", "costs", "constraints", "SqpOptions", "IpoptOptions", "SOLVERS",
           "Iterate", "LogIterates", "RecordIterates"]

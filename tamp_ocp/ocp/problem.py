"""The trajectory problem: knots of joint positions with named, weighted costs and named constraints.

Decision variables are the joint positions at the knots, ``Q`` of shape (horizon + 1, nq); the controls are
the joint velocities between knots, ``us[k] = (Q[k+1] - Q[k]) / dt`` (the robots here are velocity
controlled). Terms follow Crocoddyl's ``addCost``: every term has a name, costs have a weight, and both can be
changed by name (so Hydra can override any of them).

Smooth terms are symbolic CasADi expressions of ``Q``; each also has a numeric twin (``value``) computed
without CasADi, which the tests compare against. Collision terms are linearised numerically at each iterate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, Sequence

import casadi as ca
import numpy as np

from tamp_ocp.errors import ConfigError
from tamp_ocp.robot import RobotModel, SymbolicKinematics

_KINEMATICS_CACHE: dict[int, SymbolicKinematics] = {}


def symbolic_kinematics(robot: RobotModel) -> SymbolicKinematics:
    """One :class:`SymbolicKinematics` per pin.Model (building it is cheap, but frame functions are cached)."""
    key = id(robot.model)
    if key not in _KINEMATICS_CACHE:
        _KINEMATICS_CACHE[key] = SymbolicKinematics(robot.model)
    return _KINEMATICS_CACHE[key]


class CostTerm(Protocol):
    def expression(self, problem: "TrajectoryProblem") -> ca.SX: ...
    def value(self, problem: "TrajectoryProblem", Q: np.ndarray) -> float: ...


class ConstraintTerm(Protocol):
    """lb ≤ residual(Q) ≤ ub (smooth; linear ones are enforced exactly by the solvers)."""

    def residual(self, problem: "TrajectoryProblem") -> tuple[ca.SX, np.ndarray, np.ndarray]: ...
    def value(self, problem: "TrajectoryProblem", Q: np.ndarray) -> np.ndarray: ...


class LinearisedConstraintTerm(Protocol):
    """margin(Q) ≥ 0 evaluated numerically; ``linearize`` gives margins and their (m, nz) Jacobian."""

    def linearize(self, problem: "TrajectoryProblem", Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]: ...
    def value(self, problem: "TrajectoryProblem", Q: np.ndarray) -> np.ndarray: ...


@dataclass
class _Cost:
    term: CostTerm
    weight: float


class TrajectoryProblem:
    """A trajectory over ``horizon`` intervals (``horizon + 1`` knots) of ``dt`` seconds for ``robot``."""

    def __init__(self, robot: RobotModel, horizon: int, dt: float, name: str = "trajectory"):
        if horizon < 1:
            raise ConfigError("horizon", horizon, "an integer >= 1")
        if dt <= 0:
            raise ConfigError("dt", dt, "a positive number of seconds")
        self.robot, self.horizon, self.dt, self.name = robot, int(horizon), float(dt), name
        self.nq = robot.nq
        self.n_knots = self.horizon + 1
        self.nz = self.n_knots * self.nq
        self.z = ca.SX.sym("z", self.nz)
        self.Q = ca.reshape(self.z, self.nq, self.n_knots).T  # (n_knots, nq): row k is knot k
        # (horizon, nq): row k is the velocity over interval k; terms build on whole matrices, since one CasADi
        # operation per knot and joint from Python cost about as much as the rest of building a problem
        self.velocities = (self.Q[1:, :] - self.Q[:-1, :]) / self.dt
        self.kinematics = symbolic_kinematics(robot)
        self.costs: dict[str, _Cost] = {}
        self.constraints: dict[str, ConstraintTerm] = {}
        self.linearised: dict[str, LinearisedConstraintTerm] = {}
        self.data = robot.create_data()

    # -- building -------------------------------------------------------------------------------------
    def add_cost(self, name: str, term: CostTerm, weight: float = 1.0) -> None:
        self._check_new(name)
        self.costs[name] = _Cost(term, float(weight))
        self.__dict__.pop("compiled", None)

    def add_constraint(self, name: str, term) -> None:
        self._check_new(name)
        if hasattr(term, "linearize"):
            self.linearised[name] = term
        else:
            self.constraints[name] = term
        self.__dict__.pop("compiled", None)

    def set_weight(self, name: str, weight: float) -> None:
        if name not in self.costs:
            raise ConfigError("cost", name, list(self.costs))
        self.costs[name].weight = float(weight)
        self.__dict__.pop("compiled", None)

    def remove(self, name: str) -> None:
        for table in (self.costs, self.constraints, self.linearised):
            if name in table:
                del table[name]
                self.__dict__.pop("compiled", None)
                return
        raise ConfigError("term", name, list(self.costs) + list(self.constraints) + list(self.linearised))

    def _check_new(self, name: str) -> None:
        if name in self.costs or name in self.constraints or name in self.linearised:
            raise ConfigError("term name", name, "a name not used yet in this problem", hint=f"rename the second '{name}'")

    # -- helpers for terms ----------------------------------------------------------------------------
    def knots(self, knots: Sequence[int] | None, intervals: bool = False) -> list[int]:
        """Normalise a knot (or interval) selection: None = all; negative indices count from the end."""
        n = self.horizon if intervals else self.n_knots
        if knots is None:
            return list(range(n))
        out = []
        for k in knots:
            kk = k + n if k < 0 else k
            if not 0 <= kk < n:
                raise ConfigError("knot", k, f"an index in [-{n}, {n - 1}]")
            out.append(kk)
        return out

    def flatten(self, Q: np.ndarray) -> np.ndarray:
        return np.asarray(Q, dtype=float).reshape(self.n_knots, self.nq).ravel()

    def unflatten(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, dtype=float).reshape(self.n_knots, self.nq)

    # -- evaluation -----------------------------------------------------------------------------------
    @cached_property
    def compiled(self) -> "CompiledProblem":
        return CompiledProblem(self)

    def cost_values(self, Q: np.ndarray) -> dict[str, float]:
        """Weighted value of each cost, by the numeric twins."""
        return {n: c.weight * float(c.term.value(self, Q)) for n, c in self.costs.items()}

    def violations(self, Q: np.ndarray) -> dict[str, float]:
        """Largest violation of each constraint (0 when satisfied), by the numeric twins."""
        out = {}
        for name, term in self.constraints.items():
            r = np.atleast_1d(term.value(self, Q))
            _, lb, ub = self.compiled.bounds_of[name]
            out[name] = float(max(0.0, np.max(lb - r, initial=0.0), np.max(r - ub, initial=0.0)))
        for name, term in self.linearised.items():
            m = np.atleast_1d(term.value(self, Q))
            out[name] = float(max(0.0, -np.min(m, initial=0.0)))
        return out


class CompiledProblem:
    """CasADi functions of a problem: cost (value, gradient, Hessian), linear and nonlinear constraints."""

    def __init__(self, problem: TrajectoryProblem):
        z = problem.z
        f = ca.SX(0)
        for c in problem.costs.values():
            f += c.weight * c.term.expression(problem)
        self.bounds_of: dict[str, tuple[slice, np.ndarray, np.ndarray]] = {}
        lin_r, lin_lb, lin_ub, lin_names = [], [], [], []
        nl_r, nl_lb, nl_ub, nl_names = [], [], [], []
        for name, term in problem.constraints.items():
            r, lb, ub = term.residual(problem)
            r = ca.vec(r)
            lb = np.broadcast_to(np.asarray(lb, float), (r.shape[0],)).copy()
            ub = np.broadcast_to(np.asarray(ub, float), (r.shape[0],)).copy()
            self.bounds_of[name] = (slice(None), lb, ub)
            linear = not ca.depends_on(ca.jacobian(r, z), z)
            target = (lin_r, lin_lb, lin_ub, lin_names) if linear else (nl_r, nl_lb, nl_ub, nl_names)
            target[0].append(r)
            target[1].append(lb)
            target[2].append(ub)
            target[3].extend([name] * r.shape[0])
        self.f = ca.Function("cost", [z], [f])
        self.grad = ca.Function("cost_gradient", [z], [ca.gradient(f, z)])
        self.hess = ca.Function("cost_hessian", [z], [ca.hessian(f, z)[0]])
        gl = ca.vertcat(*lin_r) if lin_r else ca.SX(0, 1)
        self.A_lin = np.array(ca.Function("linear_jacobian", [z], [ca.jacobian(gl, z)])(np.zeros(problem.nz)))
        self.c_lin = np.array(ca.Function("linear_offset", [z], [gl])(np.zeros(problem.nz))).ravel()
        self.lin_lb = np.concatenate(lin_lb) if lin_lb else np.zeros(0)
        self.lin_ub = np.concatenate(lin_ub) if lin_ub else np.zeros(0)
        self.lin_names = lin_names
        gn = ca.vertcat(*nl_r) if nl_r else ca.SX(0, 1)
        self.g_nl = ca.Function("nonlinear", [z], [gn, ca.jacobian(gn, z)])
        self.g_nl_expr = gn
        self.nl_lb = np.concatenate(nl_lb) if nl_lb else np.zeros(0)
        self.nl_ub = np.concatenate(nl_ub) if nl_ub else np.zeros(0)
        self.nl_names = nl_names
        self.f_expr, self.lin_expr = f, gl
        lo = np.tile(problem.robot.lower, problem.n_knots)
        hi = np.tile(problem.robot.upper, problem.n_knots)
        self.lbz, self.ubz = lo, hi

"""Solvers for :class:`~tamp_ocp.ocp.problem.TrajectoryProblem`.

``sqp`` — a trust-region SQP with an ℓ1 penalty (TrajOpt, Schulman et al. 2014): at each iterate the cost is
modelled by its gradient and Hessian, nonlinear constraints and coal collision distances are linearised (the
latter through the Pinocchio Jacobian at the witness points), violations enter the QP as penalised slacks, and a
box trust region bounds the step. Steps are accepted on the ratio of true to predicted merit decrease; the
penalty grows until the constraints hold or ``max_penalty`` is reached. Linear constraints are exact.

``ipopt`` — the same convexification of the collisions, but each subproblem keeps the exact smooth cost and
nonlinear constraints and is solved by IPOPT (for comparison).

Both report each outer iterate to the ``callbacks`` of :func:`solve` (Crocoddyl's ``setCallbacks``) as an
:class:`Iterate`; :class:`LogIterates` logs them on the ``tamp_ocp.ocp`` logger, :class:`RecordIterates` keeps them.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from tamp_ocp.errors import ConfigError, OcpInfeasible
from tamp_ocp.ocp.constraints import StartState
from tamp_ocp.ocp.problem import TrajectoryProblem
from tamp_ocp.ocp.solution import Solution
from tamp_ocp.schema import SOLVERS

_LOG = logging.getLogger("tamp_ocp.ocp")


@dataclass(frozen=True, eq=False)
class Iterate:
    """One outer iterate of a solve, as the callbacks of :func:`solve` see it.

    solver: 'sqp' or 'ipopt'; iteration: 1, 2, … within one solve; z: (nz,) = ((horizon + 1) * nq,) decision
    vector after the step's accept/reject decision (the unchanged iterate when the step was rejected);
    trust_radius: half-width of the step's box (m, rad per variable); penalty: ℓ1 penalty weight μ of the step;
    accepted: whether z is the step's result; subproblem_iterations: what the step cost its subproblem solver,
    1 QP (sqp) or IPOPT's iterations (ipopt), so that their sum over a solve is ``Solution.iterations``.

    ``cost``, ``violation``, ``merit``, ``xs`` and ``us`` are evaluated from z on first access (with the problem's
    terms at that time), so a callback that only counts or keeps iterates costs the solve nothing.
    """

    solver: str
    iteration: int
    z: np.ndarray
    trust_radius: float
    penalty: float
    accepted: bool
    subproblem_iterations: int
    problem: TrajectoryProblem = field(repr=False)

    @cached_property
    def cost(self) -> float:
        """Weighted total cost at z."""
        return _Evaluator(self.problem).cost(self.z)

    @cached_property
    def violation(self) -> float:
        """Largest violation at z of a constraint or joint limit (m, rad)."""
        return _Evaluator(self.problem).max_violation(self.z)

    @cached_property
    def merit(self) -> float:
        """Merit at z, the SQP's ℓ1 penalty function: cost + penalty · (sum of constraint violations)."""
        return self.cost + self.penalty * _Evaluator(self.problem).violation_l1(self.z)

    @property
    def xs(self) -> np.ndarray:
        """(horizon + 1, nq) joint positions at the knots."""
        return self.problem.unflatten(self.z)

    @property
    def us(self) -> np.ndarray:
        """(horizon, nq) joint velocities between the knots (units/s)."""
        return np.diff(self.xs, axis=0) / self.problem.dt


Callback = Callable[[Iterate], None]


class LogIterates:
    """Callback: one record per iterate on the ``tamp_ocp.ocp`` logger, at ``level`` (default DEBUG)."""

    def __init__(self, level: int = logging.DEBUG):
        self.level = level

    def __call__(self, it: Iterate) -> None:
        if not _LOG.isEnabledFor(self.level):
            return  # nothing is evaluated for a record nobody sees
        _LOG.log(self.level, "%s it %d mu %g radius %.3g merit %.5g cost %.5g viol %.3g %s", it.solver, it.iteration,
                 it.penalty, it.trust_radius, it.merit, it.cost, it.violation, "accepted" if it.accepted else "rejected")


class RecordIterates:
    """Callback: keeps every iterate it sees in ``iterates``, in order (one solve's, or several solves' one after another)."""

    def __init__(self):
        self.iterates: list[Iterate] = []

    def __call__(self, it: Iterate) -> None:
        self.iterates.append(it)


@dataclass
class SqpOptions:
    max_iterations: int = 60
    trust_radius: float = 1.0
    min_trust_radius: float = 1e-4
    max_trust_radius: float = 5.0
    penalty: float = 100.0
    penalty_growth: float = 10.0
    max_penalty: float = 1e6
    tolerance: float = 1e-4  # largest constraint violation accepted (m, rad)
    improve_tolerance: float = 1e-6  # stop when the model predicts less decrease than this (relative)
    accept_ratio: float = 0.1
    qp_solver: str = "qpoases"
    max_time_s: float = 20.0  # wall-clock limit of one solve (status 'time_limit')
    qp_max_time_s: float = 2.0  # CPU-time limit of one QP (qpOASES)


# QP solvers by shape, least recently used first. A dense qpOASES solver for a robosuite OCP holds about 3.9 MiB, and
# the row count changes with the active collision pairs, so new shapes keep coming (2 to 5 per new problem): at 512
# entries a motion planner's process grew by 1.1 GiB in a Ray soak run's first hour (docs/reliability.md#the-qp-cache).
QP_CACHE_SIZE = 64
_QP_CACHE: OrderedDict[tuple, ca.Function] = OrderedDict()
# collision rows are padded to a multiple of this, so the QP's shape (and so its qpOASES instance, which hot-starts
# from its previous QP) changes less often from one iteration to the next: 2 objects, 10 problems, working-set
# changes per QP 5.0 → 3.5 cold, 14.8 → 10.0 initialised from a motion policy
COLLISION_ROW_BLOCK = 8


@contextlib.contextmanager
def _quiet_stdout():
    """qpOASES prints its licence banner on every solver creation, through CasADi into Python's ``sys.stdout``
    (whatever replaced it, e.g. pytest's capture); keep both it and file descriptor 1 clean."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _qp(n: int, m: int, n_dense: int, solver: str, max_time_s: float = 2.0) -> ca.Function:
    """Dense QP solver for n variables (the first n_dense with a Hessian) and m rows, cached by shape."""
    key = (n, m, n_dense, solver, max_time_s)
    if key in _QP_CACHE:
        _QP_CACHE.move_to_end(key)
    else:
        while len(_QP_CACHE) >= QP_CACHE_SIZE:
            _QP_CACHE.popitem(last=False)
        H = ca.Sparsity.dense(n_dense, n_dense)
        if n > n_dense:  # slacks: a tiny diagonal keeps the Hessian positive definite for the active-set solver
            H = ca.diagcat(H, ca.Sparsity.diag(n - n_dense))
        opts = {"printLevel": "none", "error_on_fail": False, "CPUtime": max_time_s} if solver == "qpoases" else {"error_on_fail": False}
        if solver == "osqp":
            opts["osqp"] = {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000, "polish": True}
        if solver == "qrqp":
            opts["print_iter"] = False
            opts["print_header"] = False
        with _quiet_stdout():
            _QP_CACHE[key] = ca.conic("qp", solver, {"h": H, "a": ca.Sparsity.dense(m, n)}, opts)
    return _QP_CACHE[key]


def _call_qp(qp: ca.Function, **qp_args) -> tuple[dict, str]:
    """Call a QP solver; what qpOASES says about a failure (through CasADi into ``sys.stdout``) is returned, not printed."""
    with contextlib.redirect_stdout(io.StringIO()) as messages:
        res = qp(**qp_args)
    return res, messages.getvalue().strip()


def _solve_qp(n: int, m: int, n_dense: int, solver: str, max_time_s: float = 2.0, **qp_args) -> dict:
    """Solve one QP; if the solver reports failure, forget its (now warm-started from garbage) instance and
    retry once with a fresh one. Returns {'x': nan...} if both fail (the SQP then shrinks its trust region).

    No qrqp fallback: on these QPs it failed 94 % of the time (2 objects, one problem, every QP) and one call
    ran for minutes (its 1000 active-set iterations are not time-limited), stalling a whole Ray round."""
    key = (n, m, n_dense, solver, max_time_s)
    for fresh in (False, True):
        if fresh:
            _QP_CACHE.pop(key, None)
        qp = _qp(n, m, n_dense, solver, max_time_s)
        res, messages = _call_qp(qp, **qp_args)
        if qp.stats().get("success", False):
            return res
        _QP_CACHE.pop(key, None)
        _LOG.debug("qp failed (%s instance): %s %s %s", "fresh" if fresh else "warm", solver, qp.stats().get("return_status"), messages)
    return {"x": np.full(n, np.nan)}


class _Evaluator:
    """Numeric pieces of a compiled problem at an iterate: cost model, constraint linearisations, merit."""

    def __init__(self, problem: TrajectoryProblem):
        self.p = problem
        self.c = problem.compiled

    def nonlinear(self, z):
        g, J = self.c.g_nl(z)
        return np.array(g).ravel(), np.array(J)

    def collisions(self, z):
        Q = self.p.unflatten(z)
        parts = [t.linearize(self.p, Q) for t in self.p.linearised.values()]
        if not parts:
            return np.zeros(0), np.zeros((0, self.p.nz))
        return np.concatenate([m for m, _, _ in parts]), np.vstack([G for _, G, _ in parts])

    def violation_l1(self, z, g=None, d=None):
        if g is None:
            g, _ = self.nonlinear(z)
        if d is None:
            d, _ = self.collisions(z)
        v = np.sum(np.maximum(self.c.nl_lb - g, 0) + np.maximum(g - self.c.nl_ub, 0))
        return float(v + np.sum(np.maximum(-d, 0)))

    def max_violation(self, z):
        g, _ = self.nonlinear(z)
        d, _ = self.collisions(z)
        lin = self.c.A_lin @ z + self.c.c_lin
        parts = [np.maximum(self.c.nl_lb - g, 0), np.maximum(g - self.c.nl_ub, 0), np.maximum(-d, 0),
                 np.maximum(self.c.lin_lb - lin, 0), np.maximum(lin - self.c.lin_ub, 0),
                 np.maximum(self.c.lbz - z, 0), np.maximum(z - self.c.ubz, 0)]
        return float(max((np.max(x, initial=0.0) for x in parts)))

    def cost(self, z):
        return float(self.c.f(z))


def _project_linear(ev: _Evaluator, z: np.ndarray, qp_solver: str) -> np.ndarray:
    """Closest point to z satisfying the linear constraints and bounds (the SQP keeps them exact): z itself when it
    satisfies them already (no QP: a projection cost about 50 ms of a 0.7 s robosuite solve)."""
    c = ev.c
    n = ev.p.nz
    m = c.A_lin.shape[0]
    lin = c.A_lin @ z + c.c_lin
    tol = 1e-9  # round-off: a hold-still row of a cold guess is off by 1e-16
    if np.all(lin >= c.lin_lb - tol) and np.all(lin <= c.lin_ub + tol) and np.all(z >= c.lbz) and np.all(z <= c.ubz):
        return z
    solver = _qp(n, m, n, qp_solver)
    r, _ = _call_qp(solver, h=np.eye(n), g=np.zeros(n), a=c.A_lin, lba=c.lin_lb - lin, uba=c.lin_ub - lin, lbx=c.lbz - z, ubx=c.ubz - z)
    z_new = z + np.array(r["x"]).ravel()
    lin_new = c.A_lin @ z_new + c.c_lin
    bad = np.maximum(c.lin_lb - lin_new, 0) + np.maximum(lin_new - c.lin_ub, 0)
    if np.max(bad, initial=0.0) > 1e-6 or np.any(z_new < c.lbz - 1e-6) or np.any(z_new > c.ubz + 1e-6):
        names = sorted({c.lin_names[i] for i in np.flatnonzero(bad > 1e-6)}) or ["joint limits"]
        raise OcpInfeasible("linear constraints are inconsistent", {n: float(np.max(bad, initial=0.0)) for n in names})
    return z_new


def _report(callbacks: Sequence[Callback], problem: TrajectoryProblem, solver: str, iteration: int, z: np.ndarray, *,
            trust_radius: float, penalty: float, accepted: bool, subproblem_iterations: int = 1) -> None:
    """Hand the iterate z (nz,) to every callback, as one :class:`Iterate` (none is made when there are no callbacks)."""
    if not callbacks:
        return
    it = Iterate(solver=solver, iteration=iteration, z=z.copy(), trust_radius=trust_radius, penalty=penalty, accepted=accepted,
                 subproblem_iterations=subproblem_iterations, problem=problem)
    for callback in callbacks:
        callback(it)


def _radius_after(ratio: float, radius: float, options: SqpOptions) -> float:
    """Trust-region update on the ratio of true to predicted merit decrease (TrajOpt's rule: a fair step earns a
    larger box, a rejected one (ratio ≤ ``accept_ratio``, or NaN) shrinks it)."""
    if not ratio > options.accept_ratio:
        return 0.3 * radius
    if ratio > 0.75:
        return min(2.0 * radius, options.max_trust_radius)
    if ratio > 0.25:
        return min(1.5 * radius, options.max_trust_radius)
    return radius


def solve_sqp(problem: TrajectoryProblem, z0: np.ndarray, options: SqpOptions,
              callbacks: Sequence[Callback] = ()) -> tuple[np.ndarray, int, str]:
    """Trust-region SQP from z0 (nz,); each QP is one iteration and one :class:`Iterate` for the callbacks.
    Returns (z, iterations, status)."""
    ev, c, n = _Evaluator(problem), problem.compiled, problem.nz
    z = _project_linear(ev, np.clip(z0, c.lbz, c.ubz), options.qp_solver)
    radius, mu, iterations = options.trust_radius, options.penalty, 0
    deadline = time.perf_counter() + options.max_time_s
    m_lin, m_nl = c.A_lin.shape[0], len(c.nl_lb)
    status = "max_iterations"
    previous_violation = np.inf
    while True:
        for _ in range(options.max_iterations):
            if time.perf_counter() > deadline:
                break
            f0, grad = ev.cost(z), np.array(c.grad(z)).ravel()
            H = np.array(c.hess(z))
            g, J = ev.nonlinear(z)
            d, G = ev.collisions(z)
            merit0 = f0 + mu * ev.violation_l1(z, g, d)
            m_real = len(d)
            m_col = -(-m_real // COLLISION_ROW_BLOCK) * COLLISION_ROW_BLOCK  # padding rows: 0 ≥ −inf, their slacks fixed at 0
            if m_col > m_real:
                d = np.concatenate([d, np.full(m_col - m_real, np.inf)])
                G = np.vstack([G, np.zeros((m_col - m_real, n))])
            # variables: dz (n), s_plus (m_nl), s_minus (m_nl), s_col (m_col); all slacks ≥ 0
            nv = n + 2 * m_nl + m_col
            lin = c.A_lin @ z + c.c_lin
            A = np.zeros((m_lin + m_nl + m_col, nv))
            A[:m_lin, :n] = c.A_lin
            A[m_lin:m_lin + m_nl, :n] = J
            A[m_lin:m_lin + m_nl, n:n + m_nl] = np.eye(m_nl)
            A[m_lin:m_lin + m_nl, n + m_nl:n + 2 * m_nl] = -np.eye(m_nl)
            A[m_lin + m_nl:, :n] = G
            A[m_lin + m_nl:, n + 2 * m_nl:] = np.eye(m_col)
            lba = np.concatenate([c.lin_lb - lin, c.nl_lb - g, -d])
            uba = np.concatenate([c.lin_ub - lin, c.nl_ub - g, np.full(m_col, np.inf)])
            lbx = np.concatenate([np.maximum(c.lbz - z, -radius), np.zeros(nv - n)])
            ubx = np.concatenate([np.minimum(c.ubz - z, radius), np.full(nv - n, np.inf)])
            ubx[n + 2 * m_nl + m_real:] = 0.0
            gq = np.concatenate([grad, mu * np.ones(nv - n)])
            Hq = H + 1e-9 * np.eye(n)
            Hs = ca.diagcat(ca.DM(Hq), 1e-8 * ca.DM.eye(nv - n)) if nv > n else ca.DM(Hq)
            res = _solve_qp(nv, A.shape[0], n, options.qp_solver, options.qp_max_time_s, h=Hs, g=gq, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
            iterations += 1
            x = np.array(res["x"]).ravel()
            dz = x[:n]
            model = f0 + grad @ dz + 0.5 * dz @ H @ dz + mu * np.sum(x[n:])
            predicted = merit0 - model
            if not np.all(np.isfinite(x)) or predicted < -1e-9 * max(1.0, abs(merit0)):
                ratio = -np.inf  # the QP failed; a smaller box usually fixes it
            elif predicted <= options.improve_tolerance * max(1.0, abs(merit0)):
                _report(callbacks, problem, "sqp", iterations, z, trust_radius=radius, penalty=mu, accepted=False)
                break  # the model sees no more decrease
            else:
                z_new = z + dz
                merit1 = ev.cost(z_new) + mu * ev.violation_l1(z_new)
                ratio = (merit0 - merit1) / predicted
            accepted = ratio > options.accept_ratio
            if accepted:
                z = z_new
            _report(callbacks, problem, "sqp", iterations, z, trust_radius=radius, penalty=mu, accepted=accepted)
            radius = _radius_after(ratio, radius, options)
            if not accepted and radius < options.min_trust_radius:
                break
        violation = ev.max_violation(z)
        if violation <= options.tolerance:
            status = "converged"
            break
        if time.perf_counter() > deadline:
            status = "time_limit"
            break
        stalled = violation > 0.9 * previous_violation  # a larger penalty bought nothing: locally infeasible
        if stalled or mu * options.penalty_growth > options.max_penalty or iterations >= 4 * options.max_iterations:
            status = "infeasible"
            break
        previous_violation = violation
        mu *= options.penalty_growth
        radius = max(radius, 0.1 * options.trust_radius)
    return z, iterations, status


@dataclass
class IpoptOptions:
    max_outer: int = 20
    trust_radius: float = 1.0
    penalty: float = 1e3
    tolerance: float = 1e-4
    print_level: int = 0
    max_time_s: float = 20.0


def solve_ipopt(problem: TrajectoryProblem, z0: np.ndarray, options: IpoptOptions,
                callbacks: Sequence[Callback] = ()) -> tuple[np.ndarray, int, str]:
    """Sequential convexification of the collisions from z0 (nz,); each subproblem (exact smooth part) solved by
    IPOPT, whose iterations are counted, and reported to the callbacks as one (always accepted) :class:`Iterate`.
    Returns (z, iterations, status)."""
    ev, c, n = _Evaluator(problem), problem.compiled, problem.nz
    z = np.clip(z0, c.lbz, c.ubz)
    radius, iterations, solver, m_pad = options.trust_radius, 0, None, 0
    status = "max_iterations"
    deadline = time.perf_counter() + options.max_time_s
    for outer in range(1, options.max_outer + 1):
        if time.perf_counter() > deadline:
            break
        d, G = ev.collisions(z)
        if solver is None or len(d) > m_pad:
            m_pad = max(16, 2 * len(d))
            zs, s = problem.z, ca.SX.sym("s", m_pad)
            Gp, cp = ca.SX.sym("G", m_pad, n), ca.SX.sym("c", m_pad)
            g_all = ca.vertcat(problem.compiled.lin_expr, problem.compiled.g_nl_expr, Gp @ zs + s - cp)
            nlp = {"x": ca.vertcat(zs, s), "p": ca.vertcat(ca.vec(Gp), cp),
                   "f": problem.compiled.f_expr + options.penalty * ca.sum1(s), "g": g_all}
            solver = ca.nlpsol("ipopt_sub", "ipopt", nlp, {"print_time": False, "ipopt": {"print_level": options.print_level, "sb": "yes", "max_iter": 500,
                                                                                        "max_wall_time": options.max_time_s}})
        Gpad = np.zeros((m_pad, n))
        cpad = np.full(m_pad, -1e6)
        Gpad[:len(d)] = G
        cpad[:len(d)] = G @ z - d  # d + G (z' − z) + s ≥ 0  ⇔  G z' + s ≥ G z − d
        lbx = np.concatenate([np.maximum(c.lbz, z - radius), np.zeros(m_pad)])
        ubx = np.concatenate([np.minimum(c.ubz, z + radius), np.full(m_pad, np.inf)])
        lin_off = c.c_lin
        lbg = np.concatenate([c.lin_lb - lin_off, c.nl_lb, np.zeros(m_pad)])
        ubg = np.concatenate([c.lin_ub - lin_off, c.nl_ub, np.full(m_pad, np.inf)])
        r = solver(x0=np.concatenate([z, np.zeros(m_pad)]), p=np.concatenate([Gpad.T.ravel(), cpad]), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        sub_iterations = int(solver.stats()["iter_count"])
        iterations += sub_iterations
        z_new = np.array(r["x"]).ravel()[:n]
        step = np.max(np.abs(z_new - z))
        z = z_new
        _report(callbacks, problem, "ipopt", outer, z, trust_radius=radius, penalty=options.penalty, accepted=True,
                subproblem_iterations=sub_iterations)
        if ev.max_violation(z) <= options.tolerance and step < 1e-3:
            status = "converged"
            break
    else:
        if ev.max_violation(z) <= options.tolerance:
            status = "converged"
        else:
            status = "infeasible"
    return z, iterations, status


def solve(problem: TrajectoryProblem, init: np.ndarray | None = None, solver: str = "sqp", options=None,
          callbacks: Sequence[Callback] = (), raise_on_infeasible: bool = True) -> Solution:
    """Solve ``problem`` from ``init`` ((horizon + 1, nq), default: the start state held still).

    ``callbacks`` (Crocoddyl's ``setCallbacks``, e.g. :class:`LogIterates`, :class:`RecordIterates`) are called
    in order with an :class:`Iterate` once per outer iterate, after its accept/reject decision: each trust-region
    step of the SQP, accepted or not (as many as ``Solution.iterations``), and each convexified subproblem of
    IPOPT (``Solution.iterations`` is the sum of their ``subproblem_iterations``).

    Raises :class:`~tamp_ocp.errors.OcpInfeasible` (with the violated terms by name and the last iterate as
    ``.solution``) unless ``raise_on_infeasible`` is False.
    """
    if solver not in SOLVERS:
        raise ConfigError("solver", solver, SOLVERS)
    t0 = time.perf_counter()
    if init is None:
        init = np.tile(0.5 * (problem.robot.lower + problem.robot.upper), (problem.n_knots, 1))
        start = [t for t in problem.constraints.values() if isinstance(t, StartState)]
        if start:
            init = np.tile(np.asarray(start[0].q0, float), (problem.n_knots, 1))
    init = np.asarray(init, float)
    if init.shape != (problem.n_knots, problem.nq):
        raise ConfigError("init shape", init.shape, f"({problem.n_knots}, {problem.nq}) = (horizon + 1, nq)")
    z0 = problem.flatten(init)
    if solver == "sqp":
        z, iterations, status = solve_sqp(problem, z0, options or SqpOptions(), callbacks)
    else:
        z, iterations, status = solve_ipopt(problem, z0, options or IpoptOptions(), callbacks)
    Q = problem.unflatten(z)
    violations = problem.violations(Q)
    tol = (options.tolerance if options is not None else 1e-4)
    sol = Solution(xs=Q, us=np.diff(Q, axis=0) / problem.dt, cost=float(problem.compiled.f(z)), iterations=iterations,
                   time=time.perf_counter() - t0, violation=max(violations.values(), default=0.0), status=status,
                   costs=problem.cost_values(Q), violations=violations, solver=solver)
    closest = [t.closest(problem, Q) for t in problem.linearised.values() if hasattr(t, "closest")]
    if closest:
        sol.worst_collision = min(closest)[1]
    if status != "converged" and sol.violation <= tol:
        sol.status = "converged"
    if not sol.success and raise_on_infeasible:
        raise OcpInfeasible(status, {k: v for k, v in violations.items() if v > tol}, sol)
    return sol

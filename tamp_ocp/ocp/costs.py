"""Cost terms. Each gives a CasADi ``expression(problem)`` and a numpy ``value(problem, Q)`` twin.

Q is (horizon + 1, nq) joint positions; velocities are finite differences over dt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


def _weights(w, nq: int) -> np.ndarray:
    return np.ones(nq) if w is None else np.broadcast_to(np.asarray(w, float), (nq,)).copy()


@dataclass
class VelocityNorm:
    """Smoothness: Σ_k dt · ‖W v_k‖², v_k = (q_{k+1} − q_k)/dt; ``weights`` (nq,) scale each joint."""

    weights: np.ndarray | None = None

    def expression(self, problem) -> ca.SX:
        W = ca.diag(ca.DM(_weights(self.weights, problem.nq)))
        return problem.dt * ca.sumsqr(problem.velocities @ W)

    def value(self, problem, Q) -> float:
        V = np.diff(Q, axis=0) / problem.dt
        return float(problem.dt * np.sum((V * _weights(self.weights, problem.nq)) ** 2))


def finite_difference_matrix(n_knots: int, dt: float) -> np.ndarray:
    """K (n_knots − 1, n_knots): (Kτ)_k = (τ_{k+1} − τ_k)/dt, so A = KᵀK is Dragan's velocity metric."""
    K = np.zeros((n_knots - 1, n_knots))
    idx = np.arange(n_knots - 1)
    K[idx, idx], K[idx, idx + 1] = -1.0 / dt, 1.0 / dt
    return K


@dataclass
class PolicyDeviation:
    """‖τ − τ̂‖²_A = dt · ‖K(τ − τ̂)‖², Dragan's velocity norm (A = KᵀK): a constant offset costs nothing.

    ``reference`` (horizon + 1, nq) is the policy rollout τ̂; ``weights`` (nq,) scale each joint.
    """

    reference: np.ndarray
    weights: np.ndarray | None = None

    def expression(self, problem) -> ca.SX:
        ref = np.asarray(self.reference, float).reshape(problem.n_knots, problem.nq)
        W = ca.diag(ca.DM(_weights(self.weights, problem.nq)))
        dV = problem.velocities - ca.DM(np.diff(ref, axis=0) / problem.dt)
        return problem.dt * ca.sumsqr(dV @ W)

    def value(self, problem, Q) -> float:
        ref = np.asarray(self.reference, float).reshape(problem.n_knots, problem.nq)
        K = finite_difference_matrix(problem.n_knots, problem.dt)
        D = K @ (np.asarray(Q) - ref) * _weights(self.weights, problem.nq)
        return float(problem.dt * np.sum(D**2))


@dataclass
class StateRegularization:
    """Σ_k ‖W (q_k − q_ref)‖² over ``knots`` (None = all): pulls joints towards a rest posture."""

    reference: np.ndarray
    weights: np.ndarray | None = None
    knots: list[int] | None = field(default=None)

    def expression(self, problem) -> ca.SX:
        W = ca.diag(ca.DM(_weights(self.weights, problem.nq)))
        ks = problem.knots(self.knots)
        E = problem.Q[ks, :] - ca.DM(np.tile(np.asarray(self.reference, float), (len(ks), 1)))
        return ca.sumsqr(E @ W)

    def value(self, problem, Q) -> float:
        W = _weights(self.weights, problem.nq)
        ks = problem.knots(self.knots)
        return float(np.sum(((np.asarray(Q)[ks] - np.asarray(self.reference)) * W) ** 2))

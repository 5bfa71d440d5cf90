"""Constraint terms. Smooth ones give ``residual(problem) -> (r, lb, ub)`` in CasADi and a numeric twin
``value(problem, Q) -> r`` computed with Pinocchio/numpy; :class:`Collision` is linearised numerically from
coal distances at each iterate (TrajOpt-style convexification).

Positions in metres, angles in radians, Q is (horizon + 1, nq).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from tamp_ocp.robot import RobotModel, Scene, broad_phase, distance_gradient, forward_kinematics, geometry_placements, robot_scene_distances


@dataclass
class StartState:
    """q_0 = q0 (linear)."""

    q0: np.ndarray

    def residual(self, problem):
        return problem.Q[0, :].T, np.asarray(self.q0, float), np.asarray(self.q0, float)

    def value(self, problem, Q):
        return np.asarray(Q)[0].copy()


@dataclass
class JointBounds:
    """lower ≤ q_k[dofs] ≤ upper at ``knots`` (None = all); e.g. a gripper held open or closed (linear)."""

    lower: np.ndarray | float
    upper: np.ndarray | float
    dofs: list[int] | None = None
    knots: list[int] | None = None

    def _dofs(self, problem):
        return list(range(problem.nq)) if self.dofs is None else list(self.dofs)

    def residual(self, problem):
        ks, ds = problem.knots(self.knots), self._dofs(problem)
        r = ca.vec(problem.Q[ks, ds].T)  # knot-major: all dofs of the first knot, then the next
        lo = np.tile(np.broadcast_to(np.asarray(self.lower, float), (len(ds),)), len(ks))
        hi = np.tile(np.broadcast_to(np.asarray(self.upper, float), (len(ds),)), len(ks))
        return r, lo, hi

    def value(self, problem, Q):
        ks, ds = problem.knots(self.knots), self._dofs(problem)
        return np.asarray(Q)[np.ix_(ks, ds)].ravel()


@dataclass
class VelocityLimits:
    """|q_{k+1} − q_k| / dt ≤ limit (nq,) on ``intervals`` (None = all); limit 0 holds joints still (linear)."""

    limit: np.ndarray | float
    dofs: list[int] | None = None
    intervals: list[int] | None = None

    def _dofs(self, problem):
        return list(range(problem.nq)) if self.dofs is None else list(self.dofs)

    def residual(self, problem):
        ks, ds = problem.knots(self.intervals, intervals=True), self._dofs(problem)
        r = ca.vec(problem.velocities[ks, ds].T)  # interval-major, as value()
        lim = np.tile(np.broadcast_to(np.asarray(self.limit, float), (problem.nq,))[ds], len(ks))
        return r, -lim, lim

    def value(self, problem, Q):
        ks, ds = problem.knots(self.intervals, intervals=True), self._dofs(problem)
        V = np.diff(np.asarray(Q), axis=0) / problem.dt
        return V[np.ix_(ks, ds)].ravel()


def _world_point(problem, q, frame: str, offset: np.ndarray):
    p, R = problem.kinematics.frame_function(frame)(q)
    return p + R @ ca.DM(offset)


@dataclass
class FramePosition:
    """p_frame(q_k) + R_frame(q_k)·offset = target on ``axes`` at ``knots`` (default: the last knot).

    ``offset`` (3,) is a point in the frame (default its origin). ``tolerance`` (m) turns it into a box.
    """

    frame: str
    target: np.ndarray
    knots: list[int] = field(default_factory=lambda: [-1])
    axes: tuple[int, ...] = (0, 1, 2)
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tolerance: float = 0.0

    def residual(self, problem):
        rows = []
        for k in problem.knots(self.knots):
            p = _world_point(problem, problem.Q[k, :].T, self.frame, np.asarray(self.offset, float))
            rows += [p[a] for a in self.axes]
        target = np.tile(np.asarray(self.target, float)[list(self.axes)] if len(self.target) == 3 else np.asarray(self.target, float),
                         len(problem.knots(self.knots)))
        return ca.vertcat(*rows), target - self.tolerance, target + self.tolerance

    def value(self, problem, Q):
        data = problem.robot.model.createData()
        fid = problem.robot.frame_id(self.frame)
        out = []
        for k in problem.knots(self.knots):
            pin.framesForwardKinematics(problem.robot.model, data, np.asarray(Q)[k])
            M = data.oMf[fid]
            p = M.translation + M.rotation @ np.asarray(self.offset, float)
            out += [p[a] for a in self.axes]
        return np.array(out)


# The rotation-error rows of each supported ``axes`` of FrameOrientation, from E = R_targetᵀ R (3, 3), and its half-space row
# (value, lower bound, upper bound) that rules out the residual's other zeros, at the half-turns. The upper bounds lie above
# the largest value (3, 1): a bound met at the target would cut the QP's steps towards it, where the row is at its maximum.
_ORIENTATION_ROWS = {
    (0, 1, 2): (lambda E: [0.5 * (E[2, 1] - E[1, 2]), 0.5 * (E[0, 2] - E[2, 0]), 0.5 * (E[1, 0] - E[0, 1])],
                lambda E: (E[0, 0] + E[1, 1] + E[2, 2], 1.0, 4.0)),  # 1 + 2 cos θ ≥ 1: the error is under a quarter-turn
    (0, 1): (lambda E: [-E[1, 2], E[0, 2]], lambda E: (E[2, 2], 0.0, 2.0)),  # the frame's z axis, in the target's frame
    (2,): (lambda E: [E[1, 0]], lambda E: (E[0, 0], 0.0, 2.0)),  # the frame's x axis, in the target's frame
}


@dataclass
class FrameOrientation:
    """R_frame(q_k) = target (3, 3) at ``knots``, within ``tolerance`` (rad, per component). With E = R_targetᵀR:

    - ``axes=(0, 1, 2)``: the whole rotation; rows ½·vee(E − Eᵀ) = sin θ · axis, and 1 + 2 cos θ ≥ 1;
    - ``axes=(0, 1)``: the tilt only (the rotation about the target's z axis is free): rows (−E₁₂, E₀₂), the frame's z
      axis seen from the target's x and y, and E₂₂ ≥ 0;
    - ``axes=(2,)``: the rotation about z only (planar robots): row E₁₀, and E₀₀ ≥ 0.

    Each row is the rotation error's component (rad) for small errors. ½·vee(E − Eᵀ) alone is zero at every half-turn
    as well (θ = π about any axis): the SQP started from robosuite policy rollouts that ended with the hand turned
    1.6–2.7 rad from the target's yaw converged to such a half-turn, the gripper tilted 15–25°. The last row of each
    knot rules those out."""

    frame: str
    target: np.ndarray
    knots: list[int] = field(default_factory=lambda: [-1])
    axes: tuple[int, ...] = (0, 1, 2)
    tolerance: float = 0.0

    def __post_init__(self):
        self.axes = tuple(self.axes)
        if self.axes not in _ORIENTATION_ROWS:
            raise ValueError(f"FrameOrientation axes={self.axes}: one of {', '.join(map(str, _ORIENTATION_ROWS))}")

    def _rows(self, E) -> tuple[list, list, list]:
        error, half_space = _ORIENTATION_ROWS[self.axes]
        value, lo, hi = half_space(E)
        rows = error(E)
        return rows + [value], [-self.tolerance] * len(rows) + [lo], [self.tolerance] * len(rows) + [hi]

    def residual(self, problem):
        Rt = ca.DM(np.asarray(self.target, float))
        rows, lb, ub = [], [], []
        for k in problem.knots(self.knots):
            _, R = problem.kinematics.frame_function(self.frame)(problem.Q[k, :].T)
            r, lo, hi = self._rows(Rt.T @ R)
            rows, lb, ub = rows + r, lb + lo, ub + hi
        return ca.vertcat(*rows), np.array(lb), np.array(ub)

    def value(self, problem, Q):
        data = problem.robot.model.createData()
        fid = problem.robot.frame_id(self.frame)
        Rt = np.asarray(self.target, float)
        out = []
        for k in problem.knots(self.knots):
            pin.framesForwardKinematics(problem.robot.model, data, np.asarray(Q)[k])
            out += self._rows(Rt.T @ data.oMf[fid].rotation)[0]
        return np.array(out, dtype=float)


@dataclass
class Holding:
    """An object rigidly attached to ``frame`` at ``object_in_frame`` (SE3, from the grasp) has its centre at
    ``target`` on ``axes`` at ``knots``. Its collisions are handled by attaching its shape to the robot
    (:meth:`RobotModel.with_attached`) for the :class:`Collision` term."""

    frame: str
    object_in_frame: pin.SE3
    target: np.ndarray
    knots: list[int] = field(default_factory=lambda: [-1])
    axes: tuple[int, ...] = (0, 1, 2)
    tolerance: float = 0.0

    def _as_frame_position(self) -> FramePosition:
        return FramePosition(self.frame, self.target, self.knots, self.axes, self.object_in_frame.translation, self.tolerance)

    def residual(self, problem):
        return self._as_frame_position().residual(problem)

    def value(self, problem, Q):
        return self._as_frame_position().value(problem, Q)


@dataclass
class Collision:
    """Signed distance between the robot's geometry and ``scene`` ≥ ``d_safe`` (m) at ``knots`` (None = all)
    and, with ``midpoints``, at the half-way configuration of each interval (so fast motions do not tunnel).

    Only pairs closer than ``d_safe + activation`` enter the linearisation. ``robot`` overrides the problem's
    robot model, e.g. with a held object attached.
    """

    scene: Scene
    d_safe: float = 0.05
    knots: list[int] | None = None
    midpoints: bool = True
    activation: float = 0.5
    robot: RobotModel | None = None
    _data: object = field(default=None, init=False, repr=False)
    _recent: dict = field(default_factory=dict, init=False, repr=False)

    # The SQP linearises at its iterate and then evaluates its trial point; whether the step is accepted or
    # not, the next iterate is one of the two. Keeping the last two results halves the coal and Jacobian work
    # (and the solve's final checks, violations() and closest(), come for free).
    _RECENT = 2

    def _configurations(self, problem, Q):
        Q = np.asarray(Q)
        ks = problem.knots(self.knots)
        configs = [(Q[k], {k: 1.0}, f"k{k}") for k in ks]
        if self.midpoints:
            kset = set(ks)
            configs += [(0.5 * (Q[k] + Q[k + 1]), {k: 0.5, k + 1: 0.5}, f"k{k}.5") for k in range(problem.horizon) if k in kset and k + 1 in kset]
        return configs

    def _robot(self, problem) -> RobotModel:
        return self.robot if self.robot is not None else problem.robot

    def linearize(self, problem, Q):
        """(margins (m,), Jacobian (m, nz), pair labels) at Q; the arrays are read-only (shared by the memo)."""
        Q = np.ascontiguousarray(Q, dtype=float)
        key = (id(problem), Q.shape, Q.tobytes())
        if key not in self._recent:
            if len(self._recent) >= self._RECENT:
                self._recent.pop(next(iter(self._recent)))
            margins, G, labels = self._linearize(problem, Q)
            margins.flags.writeable = G.flags.writeable = False
            self._recent[key] = (margins, G, labels)
        return self._recent[key]

    def _linearize(self, problem, Q):
        robot = self._robot(problem)
        if self._data is None:
            self._data = robot.create_data()
        margins, rows, labels = [], [], []
        configs, reach = self._configurations(problem, Q), self.d_safe + self.activation
        if not configs or not self.scene.obstacles:
            return np.zeros(0), np.zeros((0, problem.nz)), []
        placements = []
        for q, _, _ in configs:
            forward_kinematics(robot, self._data, q)
            placements.append(geometry_placements(self._data))
        # one vectorised broad phase for the whole trajectory; coal and the Jacobians only where a pair is in reach
        near = broad_phase(robot, self.scene, np.array([R for R, _ in placements]), np.array([t for _, t in placements]), reach)
        for (q, weights, label), candidates in zip(configs, near):
            if not candidates.any():
                continue
            forward_kinematics(robot, self._data, q)
            for w in robot_scene_distances(robot, self._data, self.scene, reach, candidates):
                g = distance_gradient(robot, self._data, w)
                row = np.zeros(problem.nz)
                for k, a in weights.items():
                    row[k * problem.nq:(k + 1) * problem.nq] += a * g
                margins.append(w.distance - self.d_safe)
                rows.append(row)
                labels.append(f"{w.geometry}|{w.obstacle}@{label}")
        if not rows:
            return np.zeros(0), np.zeros((0, problem.nz)), []
        return np.array(margins), np.array(rows), labels

    def value(self, problem, Q):
        m, _, _ = self.linearize(problem, Q)
        return m

    def closest(self, problem, Q) -> tuple[float, str]:
        """Smallest margin and the pair that has it (for diagnostics and failure facts)."""
        m, _, labels = self.linearize(problem, Q)
        if len(m) == 0:
            return np.inf, ""
        i = int(np.argmin(m))
        return float(m[i]), labels[i]

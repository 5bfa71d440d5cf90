"""Free kinematics functions ``f(robot, data, q)`` that write into ``data`` (Pinocchio style).

Jacobians are the translational rows in the LOCAL_WORLD_ALIGNED convention: ``J @ dq`` is the world-frame
velocity (m/s per unit joint velocity) of the point.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from tamp_ocp.robot.model import RobotData, RobotModel


def forward_kinematics(robot: RobotModel, data: RobotData, q: np.ndarray) -> None:
    """Joint, frame and collision-geometry placements at ``q`` (nq,), plus joint Jacobians."""
    pin.computeJointJacobians(robot.model, data.data, q)  # also runs forward kinematics
    pin.updateFramePlacements(robot.model, data.data)
    pin.updateGeometryPlacements(robot.model, data.data, robot.geometry, data.geometry)


def frame_placement(robot: RobotModel, data: RobotData, frame: str) -> pin.SE3:
    """World placement of ``frame`` (after :func:`forward_kinematics`)."""
    return data.data.oMf[robot.frame_id(frame)]


def frame_position(robot: RobotModel, data: RobotData, q: np.ndarray, frame: str) -> np.ndarray:
    """World position (3,) of ``frame`` at ``q``."""
    forward_kinematics(robot, data, q)
    return frame_placement(robot, data, frame).translation.copy()


def point_jacobian(robot: RobotModel, data: RobotData, joint_id: int, point: np.ndarray) -> np.ndarray:
    """(3, nv) Jacobian of a world point rigidly attached to joint ``joint_id`` (after forward_kinematics).

    v_p = v_j + ω × (p − o_j), so J_p = J_v − [p − o_j]_× J_ω.
    """
    J = pin.getJointJacobian(robot.model, data.data, joint_id, pin.LOCAL_WORLD_ALIGNED)
    r = np.asarray(point) - data.data.oMi[joint_id].translation
    return J[:3] - pin.skew(r) @ J[3:]


def frame_jacobian(robot: RobotModel, data: RobotData, q: np.ndarray, frame: str) -> np.ndarray:
    """(3, nv) translational Jacobian of ``frame`` at ``q``."""
    forward_kinematics(robot, data, q)
    fid = robot.frame_id(frame)
    return point_jacobian(robot, data, robot.model.frames[fid].parentJoint, data.data.oMf[fid].translation)


def inverse_kinematics(robot: RobotModel, data: RobotData, frame: str, target: pin.SE3, q0: np.ndarray,
                       weights: np.ndarray = np.ones(6), dofs: list[int] | None = None, iterations: int = 500,
                       damping: float = 1e-4, tolerance: float = 1e-6, posture_gain: float = 0.2,
                       max_error_step: float = 0.05) -> tuple[np.ndarray, float]:
    """Damped least-squares IK from ``q0``: q such that ``frame`` reaches ``target``, moving only ``dofs``
    (default all) within the robot's limits. ``weights`` (6,) scale the error (translation m, rotation rad,
    in the frame's local axes; 0 frees a component, e.g. the yaw about a vertical tool axis).

    Returns (q (nq,), weighted error norm). Starting from the current configuration keeps the solution on
    the same branch of a redundant arm, as a trajectory from ``q0`` needs; ``posture_gain`` pulls it towards
    ``q0`` in the task's null space, so a redundant arm ends near the joint-space closest solution."""
    m, d = robot.model, data.data
    fid = robot.frame_id(frame)
    dofs = list(range(m.nv)) if dofs is None else list(dofs)
    W = np.diag(weights)
    q_start = np.asarray(q0, float)
    q = np.clip(q_start.copy(), robot.lower, robot.upper)
    err = np.inf
    for _ in range(iterations):
        pin.framesForwardKinematics(m, d, q)
        e = W @ pin.log6(d.oMf[fid].actInv(target)).vector  # error in the frame's local axes
        err = float(np.linalg.norm(e))
        J = W @ pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL)[:, dofs]
        J_pinv = J.T @ np.linalg.inv(J @ J.T + damping * np.eye(6))
        if err > max_error_step:  # small steps follow the target continuously instead of jumping branches
            e = e * (max_error_step / err)
        posture = posture_gain * (q_start[dofs] - q[dofs])
        dq = J_pinv @ e + (np.eye(len(dofs)) - J_pinv @ J) @ posture
        if err < tolerance and np.linalg.norm(dq) < tolerance:
            break
        step = np.zeros(m.nv)
        step[dofs] = dq
        q = np.clip(pin.integrate(m, q, step), robot.lower, robot.upper)
    return q, err

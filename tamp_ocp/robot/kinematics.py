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

"""Scripted grasps in MuJoCo that measure what the symbolic ``ready`` should allow (docs/notes/learning_robosuite.md):
no planner, no policy, the Pinocchio model's Jacobian driving robosuite's joint-velocity controller."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from tamp_ocp.domains.robosuite.actions import ARM, grasp_point, grasp_rise, grasp_rotations
from tamp_ocp.domains.robosuite.symbolic import holding, lifted, top
from tamp_ocp.robot.kinematics import inverse_kinematics


def straight_grasp(domain, sim, problem, o: str, yaw: float = 0.0, offset=(0.0, 0.0), tilt=(0.0, 0.0)) -> bool:
    """Whether object ``o`` is held and lifted after a straight grasp: the hand placed by IK 8 cm above o's top, in
    the expert's grasp rotation turned ``yaw`` (rad) about the vertical and tilted ``tilt`` (rad) about the grip's x
    (the fingers' closing axis) then y, ``offset`` (m) along the expert's grip x and y off o's axis; a resolved-rate
    descent to the expert's grasp point (shifted by the same offset, the orientation held), 15 steps closing, the
    expert's lift (:func:`grasp_rise`) in 30 steps."""
    robot = domain.robot
    data, frame = robot.model.createData(), robot.frame_id("grip_site")
    state = domain.reset(sim, problem)
    c, s = np.cos(yaw), np.sin(yaw)
    R0 = grasp_rotations(state, o, robot)[0]
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R0 @ pin.exp3(np.array([tilt[0], 0.0, 0.0])) @ pin.exp3(np.array([0.0, tilt[1], 0.0]))
    shift = R0[:, 0] * offset[0] + R0[:, 1] * offset[1]
    shift[2] = 0.0
    above = np.r_[state.object_centre(state.names.index(o))[:2], top(state, o) + 0.08] + shift
    q, _ = inverse_kinematics(robot, robot.create_data(), "grip_site", pin.SE3(R, above), state.robot, dofs=ARM)
    state = sim.reset(q[:7], problem.positions, problem.yaws)
    target = grasp_point(state, o, domain.ocp) + shift
    rise = grasp_rise(state, o, domain.ocp)

    def step(p, close):
        q = np.r_[sim.state().robot[:7], 0.0]
        pin.framesForwardKinematics(robot.model, data, q)
        pin.computeJointJacobians(robot.model, data, q)
        M = data.oMf[frame]
        e = np.r_[p - M.translation, pin.log3(R @ M.rotation.T)]
        J = pin.getFrameJacobian(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:, :7]
        qd = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), 4.0 * e)
        sim.step(np.r_[np.clip(qd / sim.velocity_scale, -1, 1), 1.0 if close else -1.0])

    start = state.grip_pos.copy()
    for t in range(1, 31):
        step(start + t / 30 * (target - start), False)
    for _ in range(15):
        step(target, True)
    for t in range(1, 31):
        step(target + np.array([0.0, 0.0, rise * t / 30]), True)
    return bool(holding(sim.state(), o) and lifted(sim.state(), o))

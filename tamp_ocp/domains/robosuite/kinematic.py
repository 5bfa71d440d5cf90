"""π_motion rolled out on the Pinocchio model instead of in MuJoCo: the policy rollout that initialises an OCP
(report §1.3) without the simulator's cost.

A MuJoCo step of PickPlace costs about 7 ms, most of it robosuite's Python controller path; a rollout of an action
takes 30–90 of them, more than the SQP iterations the warm start saves. Here one step is

    q ← clip(q + dt · v_max · clip(u[:7], −1, 1), q_min, q_max),   gripper ← sign(u[7]),

(robosuite's JOINT_VELOCITY controller tracks the commanded velocities, ``v_max`` its output limit) and the
observation is rebuilt from Pinocchio's grip-site placement at q and the objects' poses: each stays where it is,
except the one held when the rollout starts, which moves rigidly with the grip site. What this leaves out — the
controller's tracking lag, contacts, a grasp closing — the OCP corrects: the rollout is only its initial guess and
the reference of the deviation cost. tests/test_robosuite.py bounds its difference from MuJoCo's rollout of the
same commands.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from tamp_ocp.domains.robosuite.sim import RobosuiteState
from tamp_ocp.robot.model import RobotModel


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion (4,) of a rotation matrix (3, 3)."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


class KinematicRollout:
    """One control step of the model above: ``step(state, u) -> state`` (RobosuiteState, u (8,) as the simulator
    takes it). ``held``: the index of the object held at the start (it follows the grip site), or None."""

    def __init__(self, robot: RobotModel, start: RobosuiteState, held: int | None, dt: float, velocity_scale: float):
        self.robot, self.data, self.held = robot, robot.model.createData(), held
        self.dt, self.velocity_scale = dt, velocity_scale
        self.grip_frame = robot.frame_id("grip_site")
        self.lower, self.upper = robot.lower[:7], robot.upper[:7]
        if held is not None:  # the held object's placement in the grip frame, kept constant
            grip = pin.SE3(start.grip_rot, start.grip_pos)
            obj = pin.SE3(start.object_rot(held), start.objects[held, :3])
            self.object_in_grip = grip.actInv(obj)

    def step(self, state: RobosuiteState, u: np.ndarray) -> RobosuiteState:
        u = np.clip(np.asarray(u, float), -1.0, 1.0)
        q = np.clip(state.robot[:7] + self.dt * self.velocity_scale * u[:7], self.lower, self.upper)
        gripper = 1.0 if u[7] > 0 else -1.0
        pin.framesForwardKinematics(self.robot.model, self.data, np.r_[q, 0.0])
        grip = self.data.oMf[self.grip_frame]
        objects = state.objects
        if self.held is not None:
            obj = grip.act(self.object_in_grip)
            objects = objects.copy()
            objects[self.held] = np.r_[obj.translation, quaternion_wxyz(obj.rotation)]
        return replace(state, robot=np.r_[q, gripper], grip_pos=grip.translation.copy(), grip_rot=grip.rotation.copy(), objects=objects)

"""The pick2d robot built in code: a cylinder base on a plane with a two-finger gripper.

Joints (nq = nv = 4): ``x`` (prismatic X, m), ``y`` (prismatic Y, m), ``yaw`` (revolute Z, rad) and
``gripper``: the half-opening of the fingers (m, inner face of each finger from the centre line). The base faces
its local +x axis; the grip site is the point between the fingers where a grasped object's centre sits.

Collision geometry for planning: the base cylinder and one box that covers both open fingers *and the gap
between them*. A closed finger lies inside that envelope, so planning with it is conservative, and filling the
gap keeps the optimiser from threading an obstacle between the fingers (a local minimum it cannot leave). The
object being grasped is left out of the scene by the caller. Planning shapes are ``planning_height`` tall so
that coal's penetration normals stay in the plane. The gripper joint carries no geometry (MuJoCo simulates
the real fingers).
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from tamp_ocp.robot.model import RobotModel


@dataclass(frozen=True)
class PlanarGripperParams:
    """Dimensions in metres. Defaults fit objects of radius 0.3 (the authors' 2D domain)."""

    body_radius: float = 0.4
    height: float = 0.4
    finger_start: float = 0.38  # along +x from the base centre
    finger_end: float = 1.15
    finger_width: float = 0.1
    tip_depth: float = 0.1  # inward hook at the finger end that cages a grasped object
    tip_length: float = 0.1  # its extent along the finger
    grip_offset: float = 0.75  # grip site along +x
    gripper_closed: float = 0.12  # smallest half-opening the fingers can reach
    gripper_open: float = 0.55
    workspace: tuple[float, float, float, float] = (-8.5, 8.5, -9.5, 3.5)  # x_min, x_max, y_min, y_max
    max_speed: float = 8.0  # m/s for x and y
    max_yaw_rate: float = 6.0  # rad/s
    max_gripper_rate: float = 8.0  # m/s: open to closed within one 0.1 s knot
    planning_height: float = 2.0

    @property
    def finger_length(self) -> float:
        return self.finger_end - self.finger_start

    @property
    def finger_centre(self) -> float:
        return 0.5 * (self.finger_start + self.finger_end)


def build_planar_gripper_robot(params: PlanarGripperParams = PlanarGripperParams()) -> RobotModel:
    """Pinocchio model + coal geometry of the pick2d robot (see module docstring)."""
    p = params
    model = pin.Model()
    model.name = "pick2d_robot"
    inertia = pin.Inertia.FromCylinder(10.0, p.body_radius, p.height)
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "y")
    jyaw = model.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "yaw")
    model.appendBodyToJoint(jyaw, inertia, pin.SE3.Identity())
    jg = model.addJoint(jyaw, pin.JointModelPY(), pin.SE3(np.eye(3), np.array([p.grip_offset, 0.0, 0.0])), "gripper")
    model.appendBodyToJoint(jg, pin.Inertia.FromBox(0.2, p.finger_length, p.finger_width, p.height), pin.SE3.Identity())
    base_frame = model.addFrame(pin.Frame("base", jyaw, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("grip_site", jyaw, base_frame, pin.SE3(np.eye(3), np.array([p.grip_offset, 0.0, 0.0])), pin.FrameType.OP_FRAME))

    x0, x1, y0, y1 = p.workspace
    lower = np.array([x0, y0, -4 * np.pi, p.gripper_closed])
    upper = np.array([x1, y1, 4 * np.pi, p.gripper_open])
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    model.velocityLimit = np.array([p.max_speed, p.max_speed, p.max_yaw_rate, p.max_gripper_rate])

    geometry = pin.GeometryModel()
    h = p.planning_height
    geometry.addGeometryObject(pin.GeometryObject("body", jyaw, base_frame, pin.SE3.Identity(), coal.Cylinder(p.body_radius, h)))
    width = 2.0 * (p.gripper_open + p.finger_width)
    M = pin.SE3(np.eye(3), np.array([p.finger_centre, 0.0, 0.0]))
    geometry.addGeometryObject(pin.GeometryObject("gripper", jyaw, base_frame, M, coal.Box(p.finger_length, width, h)))
    return RobotModel(model, geometry, name="pick2d_robot", lower=lower, upper=upper)

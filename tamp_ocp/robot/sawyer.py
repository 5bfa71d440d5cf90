"""The Sawyer arm of robosuite as a :class:`RobotModel`: Pinocchio from robosuite's own ``robot.xml``
(``pin.buildModelFromMJCF``, joints ``right_j0..6``), its 13 MJCF collision primitives through coal, plus the
Rethink gripper robosuite mounts on ``right_hand``:

- a ``gripper`` pseudo-joint (prismatic, no motion of any geometry) that carries the gripper command in the
  trajectory, −1 open … +1 closed as robosuite's gripper action, so one OCP plans arm and gripper together;
- the ``grip_site`` frame (robosuite's ``gripper0_right_grip_site``: ``right_hand`` + (0, 0, 0.109), rotated
  −90° about z) and the gripper's collision shapes: the base cylinder and one box per finger at its open
  position (planning treats the fingers as open, the conservative case).

The robot base is placed at ``base`` (PickPlace puts ``robot0_base`` at (−0.5, −0.1, 0.912)); robosuite's
joint names carry a ``robot0_`` prefix. Only the path of ``robot.xml`` is looked up: robosuite is not
imported here. Units: metres, radians, rad/s.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from tamp_ocp.errors import ConfigError
from tamp_ocp.robot.model import RobotModel

ARM_JOINTS = tuple(f"right_j{i}" for i in range(7))
PICKPLACE_BASE = pin.SE3(np.eye(3), np.array([-0.5, -0.1, 0.912]))
GRIP_SITE_IN_HAND = pin.SE3(pin.Quaternion(0.707105, 0.0, 0.0, -0.707105).normalized().matrix(), np.array([0.0, 0.0, 0.109]))
# Rethink gripper collision shapes in the hand frame: base cylinder (r 0.029, length 0.1, axis along hand y)
# and the fingers at their open travel (slide +0.0208 m): boxes 1 × 1.4 × 8 cm whose centres lie ±4.8 cm along y.
GRIPPER_BASE = (0.029, 0.10, pin.SE3(pin.Quaternion(0.0, 0.0, 0.707107, 0.707107).normalized().matrix(), np.array([0.004, 0.0, 0.04])))
FINGER_BOX = (0.010, 0.014, 0.080)
FINGER_Y, FINGER_Z = 0.048, 0.085


def sawyer_mjcf_path() -> Path:
    """robosuite's ``models/assets/robots/sawyer/robot.xml`` (located without importing robosuite)."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError("robosuite", "not installed", ("robosuite==1.5.1",), hint="pip install -e . installs it")
    path = Path(spec.submodule_search_locations[0]) / "models" / "assets" / "robots" / "sawyer" / "robot.xml"
    if not path.exists():
        raise ConfigError("sawyer robot.xml", str(path), ("robosuite==1.5.1",))
    return path


def _placed_on(model: pin.Model, geometry: pin.GeometryModel, base: pin.SE3) -> None:
    """Move everything attached to the universe by ``base`` (the robot's pose in the world)."""
    for i in range(1, model.njoints):
        if model.parents[i] == 0:
            model.jointPlacements[i] = base * model.jointPlacements[i]
    for f in model.frames:
        if f.parentJoint == 0 and f.name != "universe":
            f.placement = base * f.placement
    for g in geometry.geometryObjects:
        if g.parentJoint == 0:
            g.placement = base * g.placement


def build_sawyer_robot(base: pin.SE3 = PICKPLACE_BASE, velocity_limit: float = 0.45, gripper_rate: float = 20.0) -> RobotModel:
    """Sawyer + gripper: nq = 8 (``right_j0..6`` in rad, then the gripper command in [−1, 1]).

    ``velocity_limit`` (rad/s) is the planning limit of every arm joint (robosuite's JOINT_VELOCITY controller
    saturates at 0.5 rad/s; planning below it leaves room for tracking feedback); ``gripper_rate`` (1/s) bounds
    how fast the command may change between knots."""
    path = str(sawyer_mjcf_path())
    model = pin.buildModelFromMJCF(path)
    names = tuple(model.names[i] for i in range(1, model.njoints))
    if names != ARM_JOINTS:
        raise ConfigError("sawyer joints", names, ARM_JOINTS, hint="robosuite==1.5.1 ships these")
    geometry = pin.buildGeomFromMJCF(model, path, pin.GeometryType.COLLISION)
    _placed_on(model, geometry, base)

    j6 = model.getJointId("right_j6")
    hand_id = model.getFrameId("right_hand")
    hand = model.frames[hand_id].placement  # in the right_j6 joint frame
    gripper_joint = model.addJoint(j6, pin.JointModelPX(), hand, "gripper", np.array([0.0]), np.array([gripper_rate]),
                                   np.array([-1.0]), np.array([1.0]))
    model.appendBodyToJoint(gripper_joint, pin.Inertia.Zero(), pin.SE3.Identity())
    model.addFrame(pin.Frame("grip_site", j6, hand_id, hand * GRIP_SITE_IN_HAND, pin.FrameType.OP_FRAME))
    radius, length, placement = GRIPPER_BASE
    geometry.addGeometryObject(pin.GeometryObject("gripper_base_col", j6, hand_id, hand * placement, coal.Cylinder(radius, length)))
    for side, y in (("l", FINGER_Y), ("r", -FINGER_Y)):
        finger = pin.SE3(np.eye(3), np.array([0.0, y, FINGER_Z]))
        geometry.addGeometryObject(pin.GeometryObject(f"{side}_finger_col", j6, hand_id, hand * finger, coal.Box(*FINGER_BOX)))
    return RobotModel(model, geometry, "sawyer", velocity_limit=np.r_[np.full(7, velocity_limit), gripper_rate])


def sawyer_visual_geometry(base: pin.SE3 = PICKPLACE_BASE) -> pin.GeometryModel:
    """The arm's visual meshes from robosuite's ``robot.xml`` (``pin.GeometryType.VISUAL``: each object's
    ``meshPath``, ``meshScale`` and ``meshColor``), for the model of :func:`build_sawyer_robot` with the same
    ``base``: its joints 1–7 are the MJCF's, so the objects' parent joints are valid there."""
    path = str(sawyer_mjcf_path())
    visual = pin.buildGeomFromMJCF(pin.buildModelFromMJCF(path), path, pin.GeometryType.VISUAL)
    for g in visual.geometryObjects:
        if g.parentJoint == 0:
            g.placement = base * g.placement
    return visual


def sawyer_finger_axis(robot: RobotModel) -> np.ndarray:
    """Direction (3,) along which the fingers close, in the ``grip_site`` frame."""
    m = robot.model
    site = m.frames[robot.frame_id("grip_site")].placement
    hand = m.frames[robot.frame_id("right_hand")].placement
    return (site.rotation.T @ hand.rotation) @ np.array([0.0, 1.0, 0.0])

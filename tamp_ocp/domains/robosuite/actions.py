"""The OCP of each PickPlace action, built from the simulator state at the action's start.

Decision variables: the Sawyer's 7 joint angles and the gripper command at knots ``knot_steps`` control steps
apart (0.15 s). Every action: start state, joint limits, joint-velocity limits, velocity-norm smoothness,
collision avoidance (coal, SQP-linearised at knots and midpoints) against the bins and the other objects.
Target poses are reached by Pinocchio IK first; the joint-space straight line to them is the cold initial
guess, and its length sets the horizon.

- moveto(o): the open gripper stops ``approach`` m above o's grasp point, pointing down with the fingers
  across o's narrowest horizontal side;
- grasp(o): straight down to the grasp point, close the fingers while still, lift :func:`grasp_rise` m (``lift``, or
  more where o must clear a taller object);
- moveholding(o): carry o (attached to the grip frame at its measured offset, so it collides as part of the
  robot) until it is ``carry_clearance`` m above the bin walls over its compartment, gripper kept down;
- putdown(o): lower o to ``release_height`` m above the compartment floor, open while still, retreat up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from tamp_ocp.domains.robosuite.layout import BIN_FLOOR_TOP, BIN_WALL_TOP, compartment_centre
from tamp_ocp.domains.robosuite.sim import ObjectShape, RobosuiteState
from tamp_ocp.domains.robosuite.symbolic import bottom, clear_height, index, narrow_axis, object_in_grip, top
from tamp_ocp.ocp import TrajectoryProblem, constraints, costs
from tamp_ocp.robot import RobotModel, Scene
from tamp_ocp.robot.kinematics import inverse_kinematics
from tamp_ocp.robot.sawyer import FINGER_BOX, FINGER_Z, GRIP_SITE_IN_HAND, sawyer_finger_axis
from tamp_ocp.task import GroundAction

DOWN = np.array([0.0, 0.0, -1.0])
FINGERTIP_BELOW_SITE = FINGER_Z + FINGER_BOX[2] / 2 - GRIP_SITE_IN_HAND.translation[2]  # 0.016 m
ARM = list(range(7))


@dataclass
class RobosuiteOcpParams:
    knot_steps: int = 3  # control steps per knot (0.15 s)
    d_safe: float = 0.02
    approach: float = 0.10
    grasp_depth: float = 0.03  # grip site this far below the object's top (at most its half height)
    lift: float = 0.15  # m: the grasp's rise at least
    # m the rise goes beyond ``lifted``'s height: about 1 cm is lost as o settles in the hand, up to 2 more under the
    # training's execution noise (0.3): 4 of 18 noisy grasps of the milk ended short of ``lifted`` at 0.02, none at 0.04
    lift_slack: float = 0.04
    carry_clearance: float = 0.06  # object bottom above the bin walls when over its compartment
    release_height: float = 0.01  # object bottom above the compartment floor at release
    retreat: float = 0.12
    speed_fraction: float = 0.75  # of the joint velocity limit, to size horizons
    descend_knots: int = 4
    close_knots: int = 4
    lift_knots: int = 5
    open_knots: int = 3
    retreat_knots: int = 4
    hold_knots: int = 2  # still knots at the end of a free motion
    min_move_knots: int = 6
    max_move_knots: int = 30
    gripper_smoothness: float = 0.01
    tilt_tolerance: float = 0.15  # rad: the gripper stays this close to pointing down while it carries
    line_tolerance: float = 0.008  # m: straight vertical descents and lifts
    activation: float = 0.05  # m beyond d_safe within which a pair enters the linearisation (the bins are close everywhere)


@dataclass
class PlanningScene:
    """Static part of the scene (the bins' boxes, from the simulator) plus each object's current pose."""

    bin_boxes: list = field(default_factory=list)

    def scene(self, state: RobosuiteState, exclude: tuple[str, ...] = ()) -> Scene:
        scene = Scene()
        for name, size, pos, rot in self.bin_boxes:
            scene.add(name, coal.Box(*size), pin.SE3(rot, pos))
        for i, o in enumerate(state.names):
            if o not in exclude:
                scene.add(o, object_geometry(state.shapes[i]), object_placement(state, i))
        return scene


def object_geometry(shape: ObjectShape) -> coal.CollisionGeometry:
    if shape.kind == "cylinder":
        return coal.Cylinder(float(shape.half[0]), float(2 * shape.half[2]))
    return coal.Box(*(float(h) for h in 2 * shape.half))


def object_placement(state: RobosuiteState, i: int) -> pin.SE3:
    """World placement of object i's collision primitive."""
    return pin.SE3(state.object_rot(i) @ state.shapes[i].rot_in_body, state.object_centre(i))


def down_rotation(finger_axis_site: np.ndarray, finger_world: np.ndarray) -> np.ndarray:
    """Grip-site rotation with its z axis pointing down and its finger axis along the horizontal
    ``finger_world``."""
    a = np.array([finger_world[0], finger_world[1], 0.0])
    a /= np.linalg.norm(a)
    f = finger_axis_site / np.linalg.norm(finger_axis_site)
    z = np.array([0.0, 0.0, 1.0])
    return np.column_stack([a, np.cross(DOWN, a), DOWN]) @ np.column_stack([f, np.cross(z, f), z]).T


def grasp_rotations(state: RobosuiteState, o: str, robot: RobotModel) -> list[np.ndarray]:
    """Candidate grasp rotations: gripper down, fingers closing along o's narrowest horizontal axis (a
    cylinder: the current finger direction, or across it), the one closer to the current finger direction
    first and its opposite (a half turn of the wrist) second."""
    f = sawyer_finger_axis(robot)
    current = state.grip_rot @ f
    narrow = narrow_axis(state, o)
    axes = [current, np.array([-current[1], current[0], 0.0])] if narrow is None else [narrow]
    out = []
    for a in axes:
        a = np.array([a[0], a[1], 0.0])
        a = a if a @ current >= 0 else -a
        out += [down_rotation(f, a), down_rotation(f, -a)]
    return out


def grasp_rotation(state: RobosuiteState, o: str, robot: RobotModel) -> np.ndarray:
    """The preferred grasp rotation (see :func:`grasp_rotations`)."""
    return grasp_rotations(state, o, robot)[0]


def reachable_grasp(state: RobosuiteState, o: str, robot: RobotModel, data, target_point: np.ndarray, q0: np.ndarray,
                    max_error: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, IK configuration) of the grasp candidate that IK reaches from ``q0`` with the least joint
    motion; the wrist's joint limits rule some out (its last joint turns at most ±4.71 rad)."""
    best = None
    for R in grasp_rotations(state, o, robot):
        q, err = inverse_kinematics(robot, data, "grip_site", pin.SE3(R, target_point), q0, dofs=ARM)
        key = (err > max_error, float(np.max(np.abs(q[:7] - q0[:7]))))
        if best is None or key < best[0]:
            best = (key, R, q)
    return best[1], best[2]


def grasp_point(state: RobosuiteState, o: str, prm: RobosuiteOcpParams) -> np.ndarray:
    i = index(state, o)
    centre = state.object_centre(i)
    depth = min(prm.grasp_depth, state.shapes[i].half_height(state.object_rot(i)))
    # the fingertips reach FINGERTIP_BELOW_SITE below the grip site: keep them off the bin floor
    return np.array([centre[0], centre[1], max(top(state, o) - depth, BIN_FLOOR_TOP + FINGERTIP_BELOW_SITE + prm.d_safe)])


def grasp_rise(state: RobosuiteState, o: str, prm: RobosuiteOcpParams) -> float:
    """How far (m) grasp(o) lifts: ``lift``, or ``lift_slack`` beyond what brings o's bottom from where it stands to
    the symbolic ``lifted`` height (:func:`~tamp_ocp.domains.robosuite.symbolic.clear_height`)."""
    return max(prm.lift, clear_height(state, o) - bottom(state, o) + prm.lift_slack)


def _knots(q_from: np.ndarray, q_to: np.ndarray, robot: RobotModel, dt: float, prm: RobosuiteOcpParams, minimum: int | None = None) -> int:
    """Knots for a joint-space move at ``speed_fraction`` of the velocity limit, at least ``minimum``."""
    dist = np.max(np.abs(q_to[:7] - q_from[:7]) / robot.velocity_limit[:7])
    lo = prm.min_move_knots if minimum is None else minimum
    return int(np.clip(np.ceil(dist / (prm.speed_fraction * dt)), lo, max(lo, prm.max_move_knots)))


def _base(robot: RobotModel, q0: np.ndarray, horizon: int, dt: float, prm: RobosuiteOcpParams, name: str) -> TrajectoryProblem:
    prob = TrajectoryProblem(robot, horizon, dt, name=name)
    prob.add_cost("smooth", costs.VelocityNorm(weights=np.r_[np.ones(7), prm.gripper_smoothness]), weight=1.0)
    prob.add_constraint("start", constraints.StartState(q0))
    prob.add_constraint("joint_limits", constraints.JointBounds(robot.lower, robot.upper, knots=list(range(1, horizon + 1))))
    prob.add_constraint("velocity", constraints.VelocityLimits(robot.velocity_limit))
    return prob


def _gripper(prob: TrajectoryProblem, name: str, value: float, knots: list[int]) -> None:
    if knots:
        prob.add_constraint(name, constraints.JointBounds(value, value, dofs=[7], knots=knots))


def _ik(robot, data, target: pin.SE3, q_from, free_yaw: bool = False) -> np.ndarray:
    weights = np.array([1, 1, 1, 1, 1, 0.0 if free_yaw else 1.0])
    q, _ = inverse_kinematics(robot, data, "grip_site", target, q_from, weights=weights, dofs=ARM)
    return q


def _line(q_a, q_b, n):
    return np.linspace(q_a, q_b, n + 1)


def _down_switch_up(robot, data, state, o, q0, scene: PlanningScene, dt, prm: RobosuiteOcpParams, name: str, R: np.ndarray,
                    down: np.ndarray, rise: float, gripper: tuple[float, float], phases: tuple[int, int, int],
                    names: tuple[str, str], keep: tuple[np.ndarray, tuple[int, ...], float], from_switch: bool):
    """grasp and putdown: the grip site goes straight down to ``down``, holds still for ``phases[1]`` knots
    while the gripper command switches from ``gripper[0]`` to ``gripper[1]``, then rises ``rise`` m straight
    up. ``phases`` are the minimum knots of the three phases (the descent and the rise get more when the joint
    motion needs it); the orientation ``keep`` = (rotation, components, tolerance) holds from the bottom
    (``from_switch``) or from knot 1 on."""
    up = down + np.array([0.0, 0.0, rise])
    q_down = _ik(robot, data, pin.SE3(R, down), q0)
    q_up = _ik(robot, data, pin.SE3(R, up), q_down)
    k_down = _knots(q0, q_down, robot, dt, prm, phases[0])
    k_switch = k_down + phases[1]
    n_up = _knots(q_down, q_up, robot, dt, prm, phases[2])
    T = k_switch + n_up
    prob = _base(robot, q0, T, dt, prm, name)
    prob.add_constraint(names[0], constraints.FramePosition("grip_site", down, knots=[k_down]))
    prob.add_constraint("descend_straight", constraints.FramePosition("grip_site", down, knots=list(range(1, k_down)), axes=(0, 1),
                                                                      tolerance=prm.line_tolerance))
    R_keep, axes, tolerance = keep
    prob.add_constraint("gripper_down", constraints.FrameOrientation("grip_site", R_keep, knots=list(range(k_down if from_switch else 1, T + 1)),
                                                                     axes=axes, tolerance=tolerance))
    prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=ARM, intervals=list(range(k_down, k_switch))))
    prob.add_constraint(names[1], constraints.FramePosition("grip_site", up, knots=[T], tolerance=prm.line_tolerance))
    prob.add_constraint("rise_straight", constraints.FramePosition("grip_site", down, knots=list(range(k_switch + 1, T)), axes=(0, 1),
                                                                   tolerance=prm.line_tolerance))
    _gripper(prob, f"gripper_{'open' if gripper[0] < 0 else 'closed'}", gripper[0], list(range(1, k_down + 1)))
    _gripper(prob, f"gripper_{'close' if gripper[1] > 0 else 'open'}", gripper[1], list(range(k_down + 1, T + 1)))
    prob.add_constraint("clear", constraints.Collision(scene.scene(state, exclude=(o,)), d_safe=0.5 * prm.d_safe, activation=prm.activation,
                                                       knots=list(range(1, T + 1))))
    before, after_down, after_up = np.r_[q_down[:7], gripper[0]], np.r_[q_down[:7], gripper[1]], np.r_[q_up[:7], gripper[1]]
    init = np.vstack([_line(np.r_[q0[:7], gripper[0]], before, k_down), np.tile(after_down, (phases[1], 1)), _line(after_down, after_up, n_up)[1:]])
    init[0] = q0
    return prob, init


def build_ocp(action: GroundAction, state: RobosuiteState, robot: RobotModel, scene: PlanningScene, control_dt: float,
              prm: RobosuiteOcpParams = RobosuiteOcpParams()) -> tuple[TrajectoryProblem, np.ndarray]:
    """(problem, cold initial guess (horizon + 1, 8)) for ``action`` from ``state``."""
    dt = control_dt * prm.knot_steps
    data = robot.create_data()
    q0 = np.clip(state.robot, robot.lower, robot.upper)
    o = action.args[0]
    if action.name == "moveto":
        pre = grasp_point(state, o, prm) + np.array([0.0, 0.0, prm.approach])
        R, q1 = reachable_grasp(state, o, robot, data, pre, q0)
        q1[7] = -1.0
        n = _knots(q0, q1, robot, dt, prm)
        T = n + prm.hold_knots
        prob = _base(robot, q0, T, dt, prm, str(action))
        prob.add_constraint("pregrasp", constraints.FramePosition("grip_site", pre, knots=[n]))
        prob.add_constraint("gripper_down", constraints.FrameOrientation("grip_site", R, knots=[n]))
        prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=ARM, intervals=list(range(n, T))))
        _gripper(prob, "gripper_open", -1.0, list(range(1, T + 1)))
        prob.add_constraint("clear", constraints.Collision(scene.scene(state), d_safe=prm.d_safe, activation=prm.activation, knots=list(range(1, T + 1))))
        return prob, np.vstack([_line(np.r_[q0[:7], -1.0], q1, n), np.tile(q1, (prm.hold_knots, 1))])
    if action.name == "grasp":
        R = grasp_rotation(state, o, robot)
        down = grasp_point(state, o, prm)
        return _down_switch_up(robot, data, state, o, q0, scene, dt, prm, str(action), R, down, grasp_rise(state, o, prm), (-1.0, 1.0),
                               (prm.descend_knots, prm.close_knots, prm.lift_knots), ("grasp", "lift"),
                               (R, (0, 1, 2), 0.02), from_switch=True)
    i = index(state, o)
    local = object_in_grip(state, o)  # object centre in the grip frame, measured
    sh = state.shapes[i]
    half_h = sh.half_height(state.object_rot(i))
    f = sawyer_finger_axis(robot)
    R_down = down_rotation(f, state.grip_rot @ f)
    if action.name == "moveholding":
        centre = np.r_[compartment_centre(o), BIN_WALL_TOP + prm.carry_clearance + half_h]
        q1 = _ik(robot, data, pin.SE3(R_down, centre - R_down @ local), q0, free_yaw=True)
        q1[7] = 1.0
        n = _knots(q0, q1, robot, dt, prm)
        T = n + prm.hold_knots
        prob = _base(robot, q0, T, dt, prm, str(action))
        offset = pin.SE3(np.eye(3), local)
        prob.add_constraint("over_bin", constraints.Holding("grip_site", offset, centre, knots=[n]))
        # the yaw IK chose is kept: leaving it free makes the SQP creep towards a cheaper yaw for many iterations
        pin.framesForwardKinematics(robot.model, data.data, q1)
        prob.add_constraint("place_pose", constraints.FrameOrientation("grip_site", data.data.oMf[robot.frame_id("grip_site")].rotation.copy(), knots=[n]))
        prob.add_constraint("gripper_down", constraints.FrameOrientation("grip_site", R_down, knots=list(range(1, n)), axes=(0, 1),
                                                                         tolerance=prm.tilt_tolerance))
        prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=ARM, intervals=list(range(n, T))))
        _gripper(prob, "gripper_closed", 1.0, list(range(1, T + 1)))
        R_obj = state.grip_rot.T @ object_placement(state, i).rotation
        carried = robot.with_attached(f"held_{o}", object_geometry(sh), "grip_site", pin.SE3(R_obj, local))
        prob.add_constraint("clear", constraints.Collision(scene.scene(state, exclude=(o,)), d_safe=prm.d_safe, activation=prm.activation,
                                                           robot=carried, knots=list(range(1, T + 1))))
        return prob, np.vstack([_line(q0, q1, n), np.tile(q1, (prm.hold_knots, 1))])
    if action.name == "putdown":
        centre_now = state.grip_pos + state.grip_rot @ local
        release = np.r_[centre_now[:2], BIN_FLOOR_TOP + prm.release_height + half_h]
        return _down_switch_up(robot, data, state, o, q0, scene, dt, prm, str(action), state.grip_rot, release - state.grip_rot @ local,
                               prm.retreat, (1.0, -1.0), (prm.descend_knots, prm.open_knots, prm.retreat_knots), ("release", "retreat"),
                               (R_down, (0, 1), prm.tilt_tolerance), from_switch=False)
    raise ValueError(f"unknown robosuite action {action.name}")


def controls(xs: np.ndarray, q_measured: np.ndarray, k: int, s: int, prm: RobosuiteOcpParams, control_dt: float,
             velocity_scale: float) -> np.ndarray:
    """Action (8,) for control step ``s`` of knot interval ``k``: joint velocities that reach the linearly
    interpolated knot at the end of this step from the measured joints (scaled by robosuite's 0.5 rad/s
    output range), and the gripper command of knot k + 1 (±1)."""
    alpha = (s + 1) / prm.knot_steps
    target = xs[k, :7] + alpha * (xs[k + 1, :7] - xs[k, :7])
    v = (target - q_measured[:7]) / control_dt
    return np.r_[np.clip(v / velocity_scale, -1.0, 1.0), 1.0 if xs[k + 1, 7] > 0 else -1.0]

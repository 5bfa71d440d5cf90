"""The OCP of each pick2d action, built from the simulator state at the action's start.

Every action: start state, joint and velocity limits, velocity-norm smoothness, collision avoidance (coal,
SQP-linearised) against walls and the objects not involved, from knot 1 on (the start is where the robot is;
constraining it could only make the problem infeasible). Per action:

- moveto_and_grasp(o): drive to a pre-grasp pose ``approach`` m behind o along the heading, move straight in
  (yaw still), stop with o at the grip site, close the fingers while holding still; from a start with o already
  between the open fingers (where a policy's rollout can stop) slide straight until o is at the grip site instead;
- transfer(o, t): carry o (attached to the grip frame at its measured offset) until its centre is over t;
- place_and_retreat(o, t): open the fingers while still, back away ``retreat`` m along the heading.

The horizon is the schema's default, lengthened when the distance needs it at ``speed_fraction`` of the
speed limit. Knot spacing is the simulator's control step.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from tamp_ocp.domains.pick2d.sim import Pick2DState
from tamp_ocp.domains.pick2d.symbolic import obj_index, object_in_robot_frame, targ_index
from tamp_ocp.ocp import TrajectoryProblem, constraints, costs
from tamp_ocp.robot import RobotModel, Scene
from tamp_ocp.task import GroundAction


@dataclass
class Pick2DOcpParams:
    d_safe: float = 0.1
    approach: float = 0.8  # m: pre-grasp distance behind the object
    approach_knots: int = 4
    close_knots: int = 4
    open_knots: int = 3
    retreat: float = 1.0
    speed_fraction: float = 0.55
    smooth_weights: tuple[float, float, float, float] = (1.0, 1.0, 0.3, 0.1)
    place_yaw: float = np.pi / 2  # heading when over a target (targets are the top row: retreat downwards)
    settle_knots: int = 3  # still knots at the end of a transfer


def planning_scene(state: Pick2DState, exclude: tuple[int, ...] = ()) -> Scene:
    """Walls and objects (as tall cylinders so coal's normals stay in the plane) except ``exclude``."""
    L, p = state.layout, state.layout.robot
    scene = Scene()
    x0, x1, y0, y1 = p.workspace
    t, h = L.wall_thickness, p.planning_height
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    for name, pos, size in (("wall_left", (x0 - t, cy), (2 * t, y1 - y0 + 4 * t)), ("wall_right", (x1 + t, cy), (2 * t, y1 - y0 + 4 * t)),
                            ("wall_bottom", (cx, y0 - t), (x1 - x0 + 4 * t, 2 * t)), ("wall_top", (cx, y1 + t), (x1 - x0 + 4 * t, 2 * t))):
        scene.add(name, coal.Box(size[0], size[1], h), pin.SE3(np.eye(3), np.array([pos[0], pos[1], 0.0])))
    for i, xy in enumerate(state.objects):
        if i not in exclude:
            scene.add(f"obj{i}", coal.Cylinder(L.object_radius, h), pin.SE3(np.eye(3), np.array([xy[0], xy[1], 0.0])))
    return scene


def _heading(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw), np.sin(yaw)])


def _knots_for(distance: float, robot: RobotModel, dt: float, fraction: float, minimum: int) -> int:
    return max(minimum, int(np.ceil(distance / (fraction * robot.velocity_limit[0] * dt))))


def _base(robot: RobotModel, state: Pick2DState, horizon: int, dt: float, prm: Pick2DOcpParams, name: str) -> TrajectoryProblem:
    prob = TrajectoryProblem(robot, horizon, dt, name=name)
    prob.add_cost("smooth", costs.VelocityNorm(weights=np.asarray(prm.smooth_weights)), weight=1.0)
    # MuJoCo's soft joint limits let a finger sit a hair past its range: clip so the linear constraints agree
    prob.add_constraint("start", constraints.StartState(np.clip(state.robot, robot.lower, robot.upper)))
    prob.add_constraint("velocity", constraints.VelocityLimits(robot.velocity_limit))
    return prob


def between_fingers(local: np.ndarray, opening: float, layout, margin: float = 0.02) -> bool:
    """Object centre ``local`` (2,) (robot frame, from the grip site) lies between the fingers at the current
    half-opening (m), in front of the body, clear of the fingers by ``margin`` — and of the inward finger tips too
    where it overlaps them along x."""
    p, r = layout.robot, layout.object_radius
    tips_from = p.finger_end - p.grip_offset - p.tip_length - r  # beyond this the object overlaps the tips along x
    lateral = opening - r - margin - (p.tip_depth if local[0] > tips_from else 0.0)
    return bool(p.body_radius + r - p.grip_offset <= local[0] <= p.finger_end - p.grip_offset and abs(local[1]) <= lateral)


def _add_grasp_terms(prob: TrajectoryProblem, state: Pick2DState, prm: Pick2DOcpParams, i: int, po: np.ndarray, k_grasp: int,
                     straight: list[int] | None) -> None:
    """What every grasp of object i (at ``po``) shares: the grip site on it at ``k_grasp``, yaw still over the
    ``straight`` intervals (None: all), still while the fingers close after ``k_grasp``, open before, and clear
    of the walls and the other objects from knot 1."""
    p, T = state.layout.robot, prob.horizon
    prob.add_constraint("grasp", constraints.FramePosition("grip_site", po, knots=[k_grasp], axes=(0, 1)))
    prob.add_constraint("approach_straight", constraints.VelocityLimits(0.0, dofs=[2], intervals=straight))
    prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=[0, 1, 2], intervals=list(range(k_grasp, T))))
    prob.add_constraint("gripper_open", constraints.JointBounds(p.gripper_open, p.gripper_open, dofs=[3], knots=list(range(1, k_grasp + 1))))
    prob.add_constraint("gripper_close", constraints.JointBounds(p.gripper_closed, p.gripper_closed, dofs=[3], knots=list(range(k_grasp + 1, T + 1))))
    prob.add_constraint("clear", constraints.Collision(planning_scene(state, exclude=(i,)), d_safe=prm.d_safe, knots=list(range(1, T + 1))))


def _grasp_in_place(action, state, robot, dt, prm, q0, i, po):
    """moveto_and_grasp from a start with the object already between the open fingers: slide straight (yaw
    still) until it sits at the grip site, then close. Backing out to the usual pre-grasp would drag it."""
    p = state.layout.robot
    k_grasp = prm.approach_knots
    T = k_grasp + prm.close_knots
    prob = _base(robot, state, T, dt, prm, str(action))
    _add_grasp_terms(prob, state, prm, i, po, k_grasp, straight=None)
    q_grasp = np.array([*(po - p.grip_offset * _heading(q0[2])), q0[2], p.gripper_open])
    init = np.vstack([np.linspace(np.r_[q0[:3], p.gripper_open], q_grasp, k_grasp + 1), np.tile(q_grasp, (prm.close_knots, 1))])
    init[0] = q0
    init[k_grasp + 1:, 3] = p.gripper_closed
    return prob, init


def _unwrap_towards(yaw_from: float, yaw_to: float) -> float:
    return yaw_from + (yaw_to - yaw_from + np.pi) % (2 * np.pi) - np.pi


def build_ocp(action: GroundAction, state: Pick2DState, robot: RobotModel, dt: float,
              prm: Pick2DOcpParams = Pick2DOcpParams(), default_horizon: int = 20) -> tuple[TrajectoryProblem, np.ndarray]:
    """(problem, cold initial guess (horizon + 1, nq)) for ``action`` from ``state``."""
    p = state.layout.robot
    q0 = np.clip(state.robot, robot.lower, robot.upper)
    if action.name == "moveto_and_grasp":
        i = obj_index(action.args[0])
        po = state.objects[i]
        local = object_in_robot_frame(state, action.args[0])
        if between_fingers(local, q0[3], state.layout):
            return _grasp_in_place(action, state, robot, dt, prm, q0, i, po)
        yaw = _unwrap_towards(q0[2], np.arctan2(*(po - q0[:2])[::-1]))
        pre = po - (p.grip_offset + prm.approach) * _heading(yaw)
        n_move = _knots_for(np.linalg.norm(pre - q0[:2]), robot, dt, prm.speed_fraction, default_horizon - prm.approach_knots - prm.close_knots)
        k_pre, k_grasp = n_move, n_move + prm.approach_knots
        T = k_grasp + prm.close_knots
        prob = _base(robot, state, T, dt, prm, str(action))
        prob.add_constraint("pregrasp", constraints.FramePosition("grip_site", po, knots=[k_pre], axes=(0, 1), offset=np.array([prm.approach, 0, 0])))
        _add_grasp_terms(prob, state, prm, i, po, k_grasp, straight=list(range(k_pre, k_grasp)))
        # from knot 1: a start that touches the object (a policy's rollout can end there) must be allowed
        target_only = Scene([o for o in planning_scene(state).obstacles if o.name == f"obj{i}"])
        prob.add_constraint("clear_target", constraints.Collision(target_only, d_safe=0.02, knots=list(range(1, k_pre + 1))))
        q_pre = np.array([*(pre), yaw, p.gripper_open])
        q_grasp = np.array([*(po - p.grip_offset * _heading(yaw)), yaw, p.gripper_open])
        move = np.linspace(q0, q_pre, k_pre + 1)
        if np.linalg.norm(po - q0[:2]) < p.grip_offset + prm.approach + state.layout.object_radius + p.finger_width:
            # close to the object: back away first and turn after, so the guess does not sweep the fingers through it
            half = k_pre // 2
            move[:half + 1, 2] = q0[2]
            move[half:, 2] = np.linspace(q0[2], yaw, k_pre - half + 1)
        init = np.vstack([move, np.linspace(q_pre, q_grasp, prm.approach_knots + 1)[1:], np.tile(q_grasp, (prm.close_knots, 1))])
        init[k_grasp + 1:, 3] = p.gripper_closed
        return prob, init
    if action.name == "transfer":
        i, j = obj_index(action.args[0]), targ_index(action.args[1])
        pt = state.targets[j]
        local = object_in_robot_frame(state, action.args[0])
        offset = pin.SE3(np.eye(3), np.array([local[0], local[1], 0.0]))
        # arrive facing the target row from below, so that the retreat after the release is free
        yaw1 = _unwrap_towards(q0[2], prm.place_yaw)
        hold = prm.settle_knots
        c, s_ = np.cos(yaw1), np.sin(yaw1)
        grip_local = np.array([p.grip_offset + local[0], local[1]])
        robot1 = pt - np.array([c * grip_local[0] - s_ * grip_local[1], s_ * grip_local[0] + c * grip_local[1]])
        T = _knots_for(np.linalg.norm(robot1 - q0[:2]), robot, dt, prm.speed_fraction, default_horizon - hold) + hold
        prob = _base(robot, state, T, dt, prm, str(action))
        carried = robot.with_attached(f"held_obj{i}", coal.Cylinder(state.layout.object_radius, p.planning_height), "grip_site", offset)
        prob.add_constraint("over_target", constraints.Holding("grip_site", offset, pt, knots=[T - hold], axes=(0, 1)))
        prob.add_constraint("place_heading", constraints.JointBounds(yaw1, yaw1, dofs=[2], knots=[T - hold]))
        prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=[0, 1, 2], intervals=list(range(T - hold, T))))
        prob.add_constraint("gripper_closed", constraints.JointBounds(p.gripper_closed, p.gripper_closed, dofs=[3], knots=list(range(1, T + 1))))
        prob.add_constraint("clear", constraints.Collision(planning_scene(state, exclude=(i,)), d_safe=prm.d_safe, robot=carried, knots=list(range(1, T + 1))))
        q1 = np.array([robot1[0], robot1[1], yaw1, p.gripper_closed])
        init = np.vstack([np.linspace(q0, q1, T - hold + 1), np.tile(q1, (hold, 1))])
        return prob, init
    if action.name == "place_and_retreat":
        i = obj_index(action.args[0])
        T = prm.open_knots + max(default_horizon - prm.open_knots, 4)
        prob = _base(robot, state, T, dt, prm, str(action))
        grip0 = q0[:2] + p.grip_offset * _heading(q0[2])
        back = grip0 - prm.retreat * _heading(q0[2])
        prob.add_constraint("hold_still", constraints.VelocityLimits(0.0, dofs=[0, 1, 2], intervals=list(range(prm.open_knots))))
        prob.add_constraint("keep_yaw", constraints.VelocityLimits(0.0, dofs=[2]))
        prob.add_constraint("gripper_open", constraints.JointBounds(p.gripper_open, p.gripper_open, dofs=[3], knots=list(range(1, T + 1))))
        prob.add_constraint("retreat", constraints.FramePosition("grip_site", back, knots=[-1], axes=(0, 1)))
        prob.add_constraint("clear", constraints.Collision(planning_scene(state, exclude=(i,)), d_safe=0.5 * prm.d_safe, knots=list(range(1, T + 1))))
        q1 = q0.copy()
        q1[:2] -= prm.retreat * _heading(q0[2])
        q1[3] = p.gripper_open
        init = np.vstack([np.tile(np.r_[q0[:3], p.gripper_open], (prm.open_knots, 1)), np.linspace(np.r_[q0[:3], p.gripper_open], q1, T - prm.open_knots + 1)])
        init[0] = q0
        return prob, init
    raise ValueError(f"unknown pick2d action {action.name}")


def controls(xs: np.ndarray, state_q: np.ndarray, k: int, dt: float, robot: RobotModel, gripper_open: float, gripper_closed: float) -> np.ndarray:
    """Control u (4,) that tracks knot k+1 of ``xs`` from the measured configuration ``state_q``:
    velocity aiming at the next knot (feedback on the tracking error), gripper command from the planned opening."""
    v = (xs[k + 1, :3] - state_q[:3]) / dt
    v = np.clip(v, -1.2 * robot.velocity_limit[:3], 1.2 * robot.velocity_limit[:3])
    frac = (gripper_open - xs[k + 1, 3]) / (gripper_open - gripper_closed)
    return np.r_[v, 2.0 * np.clip(frac, 0, 1) - 1.0]


def moving_knots(action: GroundAction, horizon: int, prm: Pick2DOcpParams) -> int:
    """Last knot of the free motion of ``action`` (after it come the approach / settle / hold knots)."""
    if action.name == "moveto_and_grasp":
        return horizon - prm.approach_knots - prm.close_knots
    if action.name == "transfer":
        return horizon - prm.settle_knots
    return horizon


def detour_inits(init: np.ndarray, k_end: int, obstacle_xy: np.ndarray, clearance: float) -> list[np.ndarray]:
    """Initial guesses that pass the obstacle on either side: start → waypoint → the knot ``k_end`` of
    ``init``, with the waypoint ``clearance`` m from the obstacle, perpendicular to the straight path.

    Straight-line guesses through an obstacle can leave the SQP in a local minimum (TrajOpt restarts from
    several guesses for the same reason)."""
    start, end = init[0, :2], init[k_end, :2]
    d = end - start
    if np.linalg.norm(d) < 1e-6 or k_end < 2:
        return []
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    out = []
    for side in (1.0, -1.0):
        w = obstacle_xy + side * clearance * normal
        l1, l2 = np.linalg.norm(w - start), np.linalg.norm(end - w)
        k_w = int(np.clip(round(k_end * l1 / (l1 + l2)), 1, k_end - 1))
        guess = init.copy()
        guess[:k_w + 1, :2] = np.linspace(start, w, k_w + 1)
        guess[k_w:k_end + 1, :2] = np.linspace(w, end, k_end - k_w + 1)
        out.append(guess)
    return out

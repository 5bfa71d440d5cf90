"""The pick2d simulator: a dm_control ``mjcf`` scene stepped by MuJoCo.

Robot: a cylinder on x/y slides and a yaw hinge (velocity actuators) with two fingers on slides (position
actuators). The fingers end in inward hooks, so a closed gripper cages a cylinder. Objects are cylinders on x/y
slides with damping (they stop when released). Targets are sites. Physics runs at 100 Hz; one control step is
``control_dt`` (0.1 s = 10 physics steps).

Controls u (4,): x and y velocity (m/s, world frame), yaw rate (rad/s), gripper command in [−1 (open), 1 (closed)].
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (STACK.md gotcha 1)

from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control.rl.control import PhysicsError

from tamp_ocp.domains.pick2d.layout import Pick2DLayout
from tamp_ocp.errors import SimulationUnstable

ROBOT_GROUP = 1  # geom group of the robot: LIDAR rays skip it


@dataclass
class Pick2DState:
    """Continuous state x: robot (4,) = x, y, yaw, finger half-opening; robot_velocity (3,); objects (n, 2);
    goal (n,) target index per object; targets (8, 2)."""

    robot: np.ndarray
    robot_velocity: np.ndarray
    objects: np.ndarray
    goal: np.ndarray
    targets: np.ndarray
    layout: Pick2DLayout = field(repr=False, default_factory=Pick2DLayout)
    lidar: np.ndarray | None = None

    @property
    def n_objects(self) -> int:
        return len(self.objects)


def build_scene(n_objects: int, layout: Pick2DLayout = Pick2DLayout(), image_size: int = 0) -> mjcf.RootElement:
    """The MJCF model with ``n_objects`` objects (placed later by :meth:`Pick2DSim.reset`)."""
    p, L = layout.robot, layout
    root = mjcf.RootElement(model="pick2d")
    root.option.timestep = 0.01
    root.option.gravity = (0, 0, 0)
    root.option.integrator = "implicitfast"
    root.visual.__getattr__("global").offwidth = max(image_size, 64)
    root.visual.__getattr__("global").offheight = max(image_size, 64)
    root.default.geom.friction = (1.0, 0.005, 0.0001)
    root.asset.add("texture", name="grid", type="2d", builtin="checker", rgb1=(0.9, 0.9, 0.9), rgb2=(0.8, 0.8, 0.8), width=64, height=64)
    root.asset.add("material", name="grid", texture="grid", texrepeat=(8, 8))
    x0, x1, y0, y1 = p.workspace
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    root.worldbody.add("geom", name="floor", type="plane", size=(0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.1), pos=(cx, cy, 0), material="grid", contype=0,
                       conaffinity=0)
    root.worldbody.add("light", pos=(cx, cy, 20), dir=(0, 0, -1), directional=True)
    root.worldbody.add("camera", name="top", pos=(cx, cy, 22), quat=(1, 0, 0, 0), fovy=45)
    t = L.wall_thickness
    for name, pos, size in (("wall_left", (x0 - t, cy, 0.2), (t, 0.5 * (y1 - y0) + 2 * t, 0.2)),
                            ("wall_right", (x1 + t, cy, 0.2), (t, 0.5 * (y1 - y0) + 2 * t, 0.2)),
                            ("wall_bottom", (cx, y0 - t, 0.2), (0.5 * (x1 - x0) + 2 * t, t, 0.2)),
                            ("wall_top", (cx, y1 + t, 0.2), (0.5 * (x1 - x0) + 2 * t, t, 0.2))):
        root.worldbody.add("geom", name=name, type="box", pos=pos, size=size, rgba=(0.4, 0.4, 0.45, 1))
    for i, (tx, ty) in enumerate(layout.targets):
        root.worldbody.add("site", name=f"targ{i}", pos=(tx, ty, 0.01), size=(L.object_radius, 0.005), type="cylinder", rgba=(0.2, 0.7, 0.2, 0.4))

    robot = root.worldbody.add("body", name="robot", pos=(0, 0, 0.2))
    robot.add("joint", name="robot_x", type="slide", axis=(1, 0, 0))
    robot.add("joint", name="robot_y", type="slide", axis=(0, 1, 0))
    robot.add("joint", name="robot_yaw", type="hinge", axis=(0, 0, 1))
    robot.add("geom", name="robot_body", type="cylinder", size=(p.body_radius, 0.5 * p.height), mass=10.0, rgba=(0.2, 0.3, 0.8, 1), group=ROBOT_GROUP)
    robot.add("geom", name="robot_heading", type="box", pos=(0.25, 0, 0.21), size=(0.12, 0.04, 0.01), contype=0, conaffinity=0, rgba=(1, 1, 1, 1),
              group=ROBOT_GROUP)
    for side, s in (("left", 1.0), ("right", -1.0)):
        finger = robot.add("body", name=f"finger_{side}")
        finger.add("joint", name=f"finger_{side}", type="slide", axis=(0, s, 0), range=(p.gripper_closed, p.gripper_open), limited=True, damping=2.0)
        finger.add("geom", name=f"finger_{side}_bar", type="box", pos=(p.finger_centre, s * 0.5 * p.finger_width, 0), size=(0.5 * p.finger_length,
                                                                                                                            0.5 * p.finger_width,
                                                                                                                            0.5 * p.height), mass=0.2,
                   rgba=(0.3, 0.3, 0.3, 1), group=ROBOT_GROUP)
        finger.add("geom", name=f"finger_{side}_tip", type="box", pos=(p.finger_end - 0.5 * p.tip_length, -s * 0.5 * p.tip_depth, 0),
                   size=(0.5 * p.tip_length, 0.5 * p.tip_depth, 0.5 * p.height), mass=0.02, rgba=(0.3, 0.3, 0.3, 1), group=ROBOT_GROUP)
        root.actuator.add("position", name=f"finger_{side}", joint=f"finger_{side}", kp=600.0, kv=20.0, forcerange=(-100, 100), forcelimited=True,
                          ctrlrange=(p.gripper_closed, p.gripper_open), ctrllimited=True)
    for name, kv in (("robot_x", 1000.0), ("robot_y", 1000.0), ("robot_yaw", 100.0)):
        root.actuator.add("velocity", name=name, joint=name, kv=kv, forcerange=(-5000, 5000), forcelimited=True)

    colours = [(0.9, 0.2, 0.2, 1), (0.9, 0.6, 0.1, 1), (0.6, 0.2, 0.8, 1), (0.1, 0.7, 0.8, 1), (0.8, 0.8, 0.1, 1)]
    for i in range(n_objects):
        body = root.worldbody.add("body", name=f"obj{i}", pos=(0, 0, 0.2))
        body.add("joint", name=f"obj{i}_x", type="slide", axis=(1, 0, 0), damping=8.0)
        body.add("joint", name=f"obj{i}_y", type="slide", axis=(0, 1, 0), damping=8.0)
        body.add("geom", name=f"obj{i}", type="cylinder", size=(L.object_radius, 0.5 * p.height), mass=1.0, rgba=colours[i % len(colours)])
    return root


class Pick2DSim:
    """MuJoCo physics of one pick2d problem. ``reset(problem)`` places robot and objects; ``step(u)`` advances
    one control step; ``state()`` reads the continuous state; ``lidar()`` casts 39 rays."""

    def __init__(self, n_objects: int, layout: Pick2DLayout = Pick2DLayout(), control_dt: float = 0.1, image_size: int = 0,
                 lidar_rays: int = 39, lidar_range: float = 10.0):
        self.layout, self.n_objects, self.control_dt, self.image_size = layout, n_objects, control_dt, image_size
        self.mjcf_model = build_scene(n_objects, layout, image_size)
        self.physics = mjcf.Physics.from_mjcf_model(self.mjcf_model)
        self.n_substeps = int(round(control_dt / self.physics.model.opt.timestep))
        m = self.physics.model
        # qpos / qvel addresses, as index arrays: state() runs at every control step
        robot_joints = [m.name2id(f"robot_{a}", "joint") for a in ("x", "y", "yaw")]
        self._robot_qpos = m.jnt_qposadr[robot_joints].copy()  # (3,)
        self._robot_qvel = m.jnt_dofadr[robot_joints].copy()  # (3,)
        self._finger_qpos = m.jnt_qposadr[[m.name2id(f"finger_{s}", "joint") for s in ("left", "right")]].copy()  # (2,)
        self._obj_qpos = m.jnt_qposadr[[[m.name2id(f"obj{i}_{a}", "joint") for a in ("x", "y")] for i in range(n_objects)]].reshape(n_objects, 2).copy()
        self._robot_body = m.name2id("robot", "body")
        self.lidar_angles = np.linspace(0, 2 * np.pi, lidar_rays, endpoint=False)
        self.lidar_range = lidar_range
        self.goal = np.zeros(n_objects, dtype=int)
        self._renderer = None

    # -- state ----------------------------------------------------------------------------------------
    def reset(self, robot_q: np.ndarray, objects: np.ndarray, goal: np.ndarray) -> "Pick2DState":
        """robot_q (3 or 4,) = x, y, yaw[, finger opening]; objects (n, 2); goal (n,) target indices."""
        ph = self.physics
        ph.reset()
        d = ph.data
        d.qpos[self._robot_qpos] = robot_q[:3]
        opening = robot_q[3] if len(robot_q) > 3 else self.layout.robot.gripper_open
        d.qpos[self._finger_qpos] = opening
        d.qpos[self._obj_qpos] = np.asarray(objects, float).reshape(self.n_objects, 2)
        d.ctrl[:] = 0
        d.ctrl[:2] = opening
        self.goal = np.asarray(goal, dtype=int).copy()
        ph.forward()
        return self.state()

    def state(self, with_lidar: bool = False) -> Pick2DState:
        d = self.physics.data
        robot = np.append(d.qpos[self._robot_qpos], np.mean(d.qpos[self._finger_qpos]))
        vel = d.qvel[self._robot_qvel]  # fancy indexing: copies
        objects = d.qpos[self._obj_qpos].reshape(-1, 2)
        return Pick2DState(robot, vel, objects, self.goal.copy(), self.layout.targets, self.layout,
                           self.lidar() if with_lidar else None)

    def snapshot(self):
        """Everything needed to come back to this instant (for policy rollouts that must not count)."""
        return self.physics.get_state().copy(), self.physics.data.ctrl.copy(), self.goal.copy()

    def restore(self, snapshot) -> None:
        physics_state, ctrl, goal = snapshot
        self.physics.set_state(physics_state)
        self.physics.data.ctrl[:] = ctrl
        self.goal = goal.copy()
        self.physics.forward()

    def gripper_target(self, command: float) -> float:
        """Finger half-opening (m) for a gripper command in [−1 open, 1 closed]."""
        p = self.layout.robot
        c = float(np.clip(command, -1.0, 1.0))
        return p.gripper_open + 0.5 * (c + 1.0) * (p.gripper_closed - p.gripper_open)

    def step(self, u: np.ndarray) -> None:
        """Apply u (4,) for one control step."""
        d = self.physics.data
        d.ctrl[0] = d.ctrl[1] = self.gripper_target(u[3])
        d.ctrl[2:5] = u[:3]
        try:
            self.physics.step(self.n_substeps)  # one call: the same steps as n calls, without n Python round trips
        except PhysicsError as e:  # dm_control's check of MuJoCo's warnings after the steps
            raise SimulationUnstable(f"pick2d: {e}") from None

    # -- sensors --------------------------------------------------------------------------------------
    def lidar(self) -> np.ndarray:
        """(n_rays,) distances (m, capped at lidar_range) from the robot centre along rays evenly spaced around
        the body in its own frame (ray 0 along the heading); the robot's own geoms are skipped."""
        m, d = self.physics.model.ptr, self.physics.data.ptr
        x, y, yaw = d.qpos[self._robot_qpos]
        a = self.lidar_angles + yaw
        n = len(a)
        vec = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1).ravel()
        geomgroup = np.ones(6, dtype=np.uint8)
        geomgroup[ROBOT_GROUP] = 0
        geomid = np.zeros(n, dtype=np.int32)
        dist = np.zeros(n, dtype=np.float64)
        mujoco.mj_multiRay(m, d, np.array([x, y, 0.2]), vec, geomgroup, 1, -1, geomid, dist, n, self.lidar_range)
        dist[dist < 0] = self.lidar_range
        return np.minimum(dist, self.lidar_range)

    def render(self, size: int | None = None) -> np.ndarray:
        """(size, size, 3) uint8 top-down image."""
        size = size or self.image_size or 112
        return self.physics.render(height=size, width=size, camera_id="top")

"""π_motion rolled out on the Pinocchio model instead of in MuJoCo: the policy rollout that initialises an OCP
(report §1.3) without the simulator's cost.

A MuJoCo step of PickPlace costs about 7 ms, most of it robosuite's Python controller path; a rollout of an action
takes 30–90 of them, more than the SQP iterations the warm start saves. Here one step is

    q ← clip(q + dt · v_max · clip(u[:7], −1, 1), q_min, q_max),   gripper ← sign(u[7]),

(robosuite's JOINT_VELOCITY controller tracks the commanded velocities, ``v_max`` its output limit) and the
observation is rebuilt from Pinocchio's grip-site placement at q and the objects' poses. The finger gap moves at
``FINGER_SPEED`` toward its target: open, shut, or, closing with an object between the fingers, where the fingers
stop on it (:func:`stopped_gap`); its rate is what the observation's ``finger_gap_rate`` reads. An object is held
from the step the fingers stop on it until they open, and moves rigidly with the grip site meanwhile; the others
stay where they are. Without the fingers a grasp's rollout never saw them close, and a putdown's object stayed in the
hand after the release: the policy, seeing neither, drifted away from the expert's path in the second half of
both actions (median 0.3 rad from the solution's last configuration at the horizon, against 0.1 rad at the start).
What this still leaves out — the controller's tracking lag, contacts, an object dragged or tipped — the OCP
corrects: the rollout is only its initial guess and the reference of the deviation cost. tests/test_robosuite.py
bounds its difference from MuJoCo's rollout of the same commands.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from tamp_ocp.domains.robosuite.sim import RobosuiteState
from tamp_ocp.domains.robosuite.symbolic import between_fingers
from tamp_ocp.robot.model import RobotModel

# measured in MuJoCo (PickPlace, Sawyer, 20 Hz): the gap's rate while the fingers move, open and shut
FINGER_SPEED = 0.1  # m/s (0.10–0.11 steady, closing and opening)
OPEN_GAP, SHUT_GAP = 0.022, -0.0237  # m: held open (0.021–0.023; 0.0417 only at a reset); closed on nothing
OPEN_DELAY = 5  # control steps from the open command until the fingers move fast (4–6 measured; under 0.01 m/s before)
# closed on an object whose half-width along the closing axis is h, the gap stops at 2h − PAD_OFFSET: milk −0.0003 m
# (2h − 0.040 = −0.0002), cereal −0.0085 (−0.0100), can 0.0088 (0.0100), bread −0.0066 (0.0000)
PAD_OFFSET = 0.040


def stopped_gap(state: RobosuiteState, i: int) -> float:
    """Finger gap (m) at which fingers closing along the grip site's x axis stop on object i: from its collision
    primitive's half extent along the axis nearest to that one (the pads turn a box square to them; a cylinder's
    radius, or its half height when it lies along the fingers)."""
    sh, f = state.shapes[i], state.grip_rot[:, 0]
    R = state.object_rot(i) @ sh.rot_in_body
    if sh.kind == "cylinder":
        half = sh.half[2] if abs(f @ R[:, 2]) > np.sqrt(0.5) else sh.half[0]
    else:
        half = sh.half[int(np.argmax(np.abs(f @ R)))]
    return float(np.clip(2.0 * half - PAD_OFFSET, SHUT_GAP, OPEN_GAP))


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion (4,) of a rotation matrix (3, 3)."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


class KinematicRollout:
    """One control step of the model above: ``step(state, u) -> state`` (RobosuiteState, u (8,) as the simulator
    takes it). ``held``: the index of the object held at the start (it follows the grip site), or None; it changes
    as the fingers stop on an object or open, so one instance rolls out one trajectory."""

    def __init__(self, robot: RobotModel, start: RobosuiteState, held: int | None, dt: float, velocity_scale: float):
        self.robot, self.data = robot, robot.model.createData()
        self.dt, self.velocity_scale = dt, velocity_scale
        self.grip_frame = robot.frame_id("grip_site")
        self.lower, self.upper = robot.lower[:7], robot.upper[:7]
        self.held, self.open_steps = None, OPEN_DELAY  # steps since the open command (fingers already open: past the delay)
        if held is not None:
            self._attach(start, held)

    def _attach(self, state: RobosuiteState, i: int) -> None:
        """Object i held from ``state`` on: its placement in the grip frame kept constant."""
        grip = pin.SE3(state.grip_rot, state.grip_pos)
        self.held, self.object_in_grip = i, grip.actInv(pin.SE3(state.object_rot(i), state.objects[i, :3]))

    def _gap_target(self, state: RobosuiteState, closing: bool) -> tuple[float, int | None]:
        """Where the gap is heading and the object the fingers would stop on (None: open, or shut on nothing)."""
        if not closing:
            return OPEN_GAP, None
        if self.held is not None:
            return state.finger_gap, self.held  # stopped on it already: stays (the formula is a few mm off)
        inside = [i for i, o in enumerate(state.names) if between_fingers(state, o)]
        if not inside:
            return SHUT_GAP, None
        i = max(inside, key=lambda j: stopped_gap(state, j))  # the widest is the one the fingers meet first
        return stopped_gap(state, i), i

    def step(self, state: RobosuiteState, u: np.ndarray) -> RobosuiteState:
        u = np.clip(np.asarray(u, float), -1.0, 1.0)
        q = np.clip(state.robot[:7] + self.dt * self.velocity_scale * u[:7], self.lower, self.upper)
        closing = u[7] > 0
        self.open_steps = 0 if closing else self.open_steps + 1
        target, on = self._gap_target(state, closing)
        gap = state.finger_gap
        if not closing and self.open_steps <= OPEN_DELAY:
            target = gap
        new_gap = gap + float(np.clip(target - gap, -FINGER_SPEED * self.dt, FINGER_SPEED * self.dt))
        rate = (new_gap - gap) / self.dt
        if not closing:
            self.held = None  # the release: the object stays where the fingers let it go
        elif on is not None and self.held is None and abs(new_gap - target) < 1e-9:
            self._attach(state, on)  # the fingers stopped on it
        pin.framesForwardKinematics(self.robot.model, self.data, np.r_[q, 0.0])
        grip = self.data.oMf[self.grip_frame]
        objects = state.objects
        if self.held is not None:
            obj = grip.act(self.object_in_grip)
            objects = objects.copy()
            objects[self.held] = np.r_[obj.translation, quaternion_wxyz(obj.rotation)]
        half_step = 0.5 * (new_gap - gap)
        return replace(state, robot=np.r_[q, 1.0 if closing else -1.0], grip_pos=grip.translation.copy(), grip_rot=grip.rotation.copy(),
                       objects=objects, fingers=state.fingers + np.array([half_step, -half_step]),
                       finger_velocities=np.array([0.5 * rate, -0.5 * rate]))

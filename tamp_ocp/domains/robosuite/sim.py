"""robosuite PickPlace with the Sawyer under JOINT_VELOCITY control (7 joint velocities + gripper), wrapped
for planning: reset to a given problem, read the state planning and the predicates need, step, snapshot.

One correction to the simulator as shipped: in robosuite 1.5.1 with MuJoCo 3.2.7 the Sawyer's ``base_col``
cylinder touches ``link0_collision`` for every angle of ``right_j0`` and friction holds the joint (a command of
+1 for 0.5 s moves it 0.000 rad; every other joint moves 0.22–0.24 rad). As robosuite did for the Jaco's base
(robosuite PR #235) the base cylinder's contacts are switched off; nothing in the task reaches the base.

Inactive objects are moved out of the scene as robosuite's ``clear_objects`` does.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from tamp_ocp.domains.robosuite.layout import BIN_FLOOR_TOP, BIN_OF, CONTROL_FREQ, OBJECTS
from tamp_ocp.errors import SimulationUnstable

# MuJoCo resets its data after any of these (a NaN, Inf or > 1e10 entry in qpos, qvel, qacc: mjtWarning's
# mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC): the step is reported unstable
UNSTABLE_WARNINGS = {4: "mjWARN_BADQPOS", 5: "mjWARN_BADQVEL", 6: "mjWARN_BADQACC"}

os.environ.setdefault("MUJOCO_GL", "egl")


def quaternion_matrix(wxyz) -> np.ndarray:
    """Rotation matrix (3, 3) of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = (float(c) for c in wxyz)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


@dataclass(frozen=True)
class ObjectShape:
    """An object's collision primitive: ``kind`` 'box' or 'cylinder', ``half`` (3,) half extents in the
    geom frame (a cylinder: radius, radius, half height), and the geom frame in the body frame."""

    name: str
    kind: str
    half: np.ndarray
    pos_in_body: np.ndarray
    rot_in_body: np.ndarray

    def half_height(self, body_rot: np.ndarray) -> float:
        """Half of the object's vertical extent (m) when its body has rotation ``body_rot``."""
        R = body_rot @ self.rot_in_body
        return float(np.abs(R[2]) @ self.half)


@dataclass
class RobosuiteState:
    """What planning and the predicates read. ``robot`` (8,): 7 joint angles (rad) and the current gripper
    command (−1 open … +1 closed); ``fingers`` (2,) finger slide positions (m), ``finger_velocities`` (2,) their
rates (m/s); ``objects`` (n, 7): position
    and quaternion (w, x, y, z) of each active object; ``grip_pos`` (3,), ``grip_rot`` (3, 3) of the grip
    site; ``in_bin`` (n,): robosuite's ``objects_in_bins`` for the active objects."""

    names: tuple[str, ...]
    robot: np.ndarray
    fingers: np.ndarray
    finger_velocities: np.ndarray
    objects: np.ndarray
    grip_pos: np.ndarray
    grip_rot: np.ndarray
    in_bin: np.ndarray
    success: bool
    shapes: tuple[ObjectShape, ...]

    @property
    def n_objects(self) -> int:
        return len(self.names)

    def object_rot(self, i: int) -> np.ndarray:
        return quaternion_matrix(self.objects[i, 3:])

    def object_centre(self, i: int) -> np.ndarray:
        """World position (3,) of object i's collision primitive (the body origin is not its centre)."""
        return self.objects[i, :3] + self.object_rot(i) @ self.shapes[i].pos_in_body

    @property
    def finger_gap(self) -> float:
        """Opening between the finger slides (m): 0.0417 fully open, about −0.023 fully closed."""
        return float(self.fingers[0] - self.fingers[1])

    @property
    def finger_gap_rate(self) -> float:
        """Rate of the opening (m/s): about −0.03 to −0.1 while the fingers close on nothing or on their way to an
        object, within ±0.02 once they have stopped on it (measured on the four objects)."""
        return float(self.finger_velocities[0] - self.finger_velocities[1])


def _controller_config():
    from robosuite.controllers import load_part_controller_config
    from robosuite.controllers.composite.composite_controller_factory import refactor_composite_controller_config

    return refactor_composite_controller_config(load_part_controller_config(default_controller="JOINT_VELOCITY"), "Sawyer", ["right"])


def env_kwargs(names) -> dict:
    """The keyword arguments of ``robosuite.make("PickPlace", **env_kwargs(names))`` for the objects ``names`` (what
    :class:`RobosuiteSim` builds, before it turns the robot base's contacts off)."""
    mode = dict(single_object_mode=2, object_type=names[0]) if len(names) == 1 else dict(single_object_mode=0)
    return dict(robots="Sawyer", controller_configs=_controller_config(), has_renderer=False, has_offscreen_renderer=False,
                use_camera_obs=False, hard_reset=False, control_freq=CONTROL_FREQ, ignore_done=True, reward_shaping=False, **mode)


def controller_state(controller) -> dict:
    """What a robosuite part controller carries from one control step to the next, copied: its arrays (the PID's
    integral and last error, the set-point, the state it last read), its ring buffers (the derivative filter) and
    its flags (anti-windup)."""
    from robosuite.utils.buffers import RingBuffer

    return {k: copy.deepcopy(v) for k, v in vars(controller).items() if isinstance(v, (np.ndarray, RingBuffer, bool, float))}


class RobosuiteSim:
    """PickPlace (``single_object_mode=2`` for one object, so ``_check_success`` is PickPlace<Object>'s; else
    mode 0 with the inactive objects cleared away), ``hard_reset=False``, no cameras.

    An episode is a function of its problem alone. ``env.reset()`` places the robot and the objects at random (numpy's
    global generator) before :meth:`reset` overwrites them, and MuJoCo's constraint solver starts every step from the
    previous accelerations (``qacc_warmstart``): left as the random placement's, they made the same problem and the
    same commands diverge after about 50 steps, from 1e-11 at the start (the policy alone on one problem succeeded in
    one process and failed in another). :meth:`reset` and :meth:`set_full_state` zero them. :meth:`snapshot` keeps
    them with the memory of the controllers (which ``env.reset()`` rebuilds) and of the gripper model, so a restored
    step repeats exactly."""

    def __init__(self, names: tuple[str, ...]):
        import robosuite as suite

        self.names = tuple(names)
        self.env = suite.make("PickPlace", **env_kwargs(self.names))
        self.env.reset()
        self._setup()

    def _setup(self):
        env = self.env
        m = env.sim.model
        base = m.geom_name2id("robot0_base_col")
        m.geom_contype[base] = 0
        m.geom_conaffinity[base] = 0
        robot = env.robots[0]
        self.arm_q = np.asarray(robot._ref_joint_pos_indexes)
        self.arm_v = np.asarray(robot._ref_joint_vel_indexes)
        self.finger_q = np.asarray(robot._ref_gripper_joint_pos_indexes["right"])
        self.finger_v = np.asarray(robot._ref_gripper_joint_vel_indexes["right"])
        self.grip_site = m.site_name2id("gripper0_right_grip_site")
        self.objects = {o.name.lower(): o for o in env.objects}
        self.body = {n: env.obj_body_id[self.objects[n].name] for n in OBJECTS}
        self.shapes = tuple(self._shape(n) for n in self.names)
        self.gripper_command = -1.0
        self.dt = 1.0 / CONTROL_FREQ
        self.velocity_scale = float(self.controller.output_max[0]) if np.ndim(self.controller.output_max) else float(self.controller.output_max)

    @property
    def controller(self):
        """The arm's joint-velocity controller: robosuite builds a new one at every ``env.reset()``."""
        return self.env.robots[0].part_controllers["right"]

    def _shape(self, name: str) -> ObjectShape:
        m = self.env.sim.model
        gid = m.geom_name2id(self.objects[name].contact_geoms[0])
        R = quaternion_matrix(m.geom_quat[gid])
        mesh = m.geom_dataid[gid]  # the contact geoms are meshes: bound their vertices (geom_size does not)
        v = m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
        lo, hi = v.min(axis=0).astype(float), v.max(axis=0).astype(float)
        kind = "cylinder" if name == "can" else "box"
        return ObjectShape(name, kind, 0.5 * (hi - lo), np.asarray(m.geom_pos[gid], float) + R @ (0.5 * (hi + lo)), R)

    # -- the bins, for the planning scene -----------------------------------------------------------------
    def bin_boxes(self) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
        """(name, full size (3,), world position (3,), world rotation (3, 3)) of every collision box of the
        two bins."""
        sim, m = self.env.sim, self.env.sim.model
        out = []
        for gid in range(m.ngeom):
            body = m.body_id2name(m.geom_bodyid[gid]) or ""
            if body in ("bin1", "bin2") and m.geom_type[gid] == 6 and (m.geom_contype[gid] or m.geom_conaffinity[gid]):
                out.append((f"{body}_{gid}", 2 * np.asarray(m.geom_size[gid], float), sim.data.geom_xpos[gid].copy(),
                            sim.data.geom_xmat[gid].reshape(3, 3).copy()))
        return out

    # -- episode ------------------------------------------------------------------------------------------
    def reset(self, robot_q: np.ndarray, positions: np.ndarray, yaws: np.ndarray) -> RobosuiteState:
        """Robot at ``robot_q`` (7,) with the gripper open; active object i at ``positions[i]`` (x, y; z from
        its shape so it rests on the bin floor) rotated by ``yaws[i]`` about z."""
        env, sim = self.env, self.env.sim
        env.reset()
        sim.data.qpos[self.arm_q] = robot_q
        sim.data.qvel[self.arm_v] = 0.0
        sim.data.qpos[self.finger_q] = (0.020833, -0.020833)
        for n in OBJECTS:
            if n not in self.names:
                sim.data.set_joint_qpos(self.objects[n].joints[0], np.array((10.0, 10.0, 10.0, 1.0, 0.0, 0.0, 0.0)))
        for i, n in enumerate(self.names):
            quat = np.array([np.cos(yaws[i] / 2), 0.0, 0.0, np.sin(yaws[i] / 2)])
            Rz = quaternion_matrix(quat)
            shape = self.shapes[i]
            z = BIN_FLOOR_TOP + shape.half_height(Rz) - (Rz @ shape.pos_in_body)[2] + 0.002
            sim.data.set_joint_qpos(self.objects[n].joints[0], np.r_[positions[i][:2], z, quat])
            sim.data.set_joint_qvel(self.objects[n].joints[0], np.zeros(6))
        sim.data.qacc_warmstart[:] = 0.0  # else the solver starts from env.reset()'s random placement: see the class
        sim.forward()
        self.gripper_command = -1.0
        return self.state()

    def full_state(self) -> np.ndarray:
        """(qpos, qvel, gripper command) of the whole MuJoCo model, flat."""
        d = self.env.sim.data
        return np.r_[d.qpos, d.qvel, self.gripper_command]

    def reset_to(self, full_state: np.ndarray) -> RobosuiteState:
        """Reset, then put the simulator in ``full_state`` (from :meth:`full_state`)."""
        self.env.reset()
        return self.set_full_state(full_state)

    def set_full_state(self, full_state: np.ndarray) -> RobosuiteState:
        """Put the simulator in ``full_state`` without resetting the environment first: the state read back, for
        replaying recorded states (:meth:`reset_to` starts an episode from one)."""
        d, nq = self.env.sim.data, self.env.sim.model.nq
        d.qpos[:] = full_state[:nq]
        d.qvel[:] = full_state[nq:-1]
        d.qacc_warmstart[:] = 0.0
        self.gripper_command = float(full_state[-1])
        self.env.sim.forward()
        return self.state()

    def state(self) -> RobosuiteState:
        env, d = self.env, self.env.sim.data
        success = bool(env._check_success())  # also refreshes env.objects_in_bins
        in_bin = np.array([bool(env.objects_in_bins[BIN_OF[n]]) for n in self.names])
        objects = np.array([np.r_[d.body_xpos[self.body[n]], d.body_xquat[self.body[n]]] for n in self.names])
        return RobosuiteState(self.names, np.r_[d.qpos[self.arm_q], self.gripper_command], d.qpos[self.finger_q].copy(), d.qvel[self.finger_v].copy(), objects,
                              d.site_xpos[self.grip_site].copy(), d.site_xmat[self.grip_site].reshape(3, 3).copy(), in_bin,
                              success, self.shapes)

    def step(self, action: np.ndarray) -> None:
        """One control step (1/20 s): ``action`` (8,) = 7 joint velocities scaled to [−1, 1] (×0.5 rad/s) and
        the gripper signal, applied as open (≤ 0 → −1) or close (> 0 → +1): the report's binary gripper. A
        regressed 0.4 would close the fingers with partial force and the object slips out."""
        action = np.clip(np.asarray(action, float), -1.0, 1.0)
        action[7] = 1.0 if action[7] > 0 else -1.0
        self.gripper_command = float(action[7])
        warnings = self.env.sim.data._data.warning
        for w in UNSTABLE_WARNINGS:
            warnings[w].number = 0
        self.env.step(action)
        diverged = [name for w, name in UNSTABLE_WARNINGS.items() if warnings[w].number]
        if diverged:  # MuJoCo has reset its data to the home pose: robosuite goes on without a word
            raise SimulationUnstable(f"robosuite: MuJoCo warned {', '.join(diverged)} at t={self.env.sim.data.time:.2f} s and reset the state")

    def snapshot(self):
        """Everything the next step reads: MuJoCo's state and solver warm start, the gripper command, each part
        controller's memory (:func:`controller_state`) and the gripper model's finger command."""
        sim = self.env.sim
        return (sim.data.qpos.copy(), sim.data.qvel.copy(), sim.data.qacc_warmstart.copy(), sim.data.time, self.gripper_command,
                {name: controller_state(c) for name, c in self.env.robots[0].part_controllers.items()},
                {arm: np.copy(g.current_action) for arm, g in self.env.robots[0].gripper.items() if hasattr(g, "current_action")})

    def restore(self, snap) -> None:
        """Back to a :meth:`snapshot`: the same commands then give the same states, bit for bit."""
        sim = self.env.sim
        qpos, qvel, warmstart, t, self.gripper_command, ctrl, fingers = snap
        sim.data.qpos[:] = qpos
        sim.data.qvel[:] = qvel
        sim.data.time = t
        for name, c in self.env.robots[0].part_controllers.items():
            for k, v in ctrl[name].items():
                setattr(c, k, copy.deepcopy(v))
        for arm, action in fingers.items():  # the gripper model's rate-limited finger command
            self.env.robots[0].gripper[arm].current_action = np.copy(action)
        sim.forward()
        sim.data.qacc_warmstart[:] = warmstart  # after forward(), which overwrites it

    def close(self) -> None:
        self.env.close()

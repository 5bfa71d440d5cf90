"""Observation of the report for pick2d (state variant), a flat float32 vector with named slices:

``goal``        (n·8)  one-hot target of each object
``grip_to_obj`` (n·2)  displacement from the grip site to each object (m, robot frame)
``obj_to_targ`` (n·2)  displacement from each object to its goal target (m, robot frame)
``grip_to_targ`` (8·2) displacement from the grip site to every target (m, robot frame)
``heading``     (2)    cos, sin of the robot yaw in the world
``gripper``     (1)    finger half-opening (m)
``velocity``    (3)    robot x, y velocity (m/s, robot frame) and yaw rate (rad/s)
``lidar``       (39)   ray distances (m; ray 0 along the heading)

Robot frame: x along the heading, y to its left. Whether an object sits between the fingers is then a bound on
one entry, where in world axes it is a product with the heading that the networks only ever learnt
approximately (offline, the same 82k-row D_motion and D_task, networks and steps, 100 held-out 1-object
problems: 0.99 success with this observation and the planar controls predicted in the robot frame too
(``PolicySpec.heading_index``), 0.64 with both in world axes).

Stage 1 of a motion policy can select e.g. ``grip_to_obj[i]``, or object i → target j as
``grip_to_targ[j] − grip_to_obj[i]``, exactly (an affine selection: one rotation turns them all).
"""

from __future__ import annotations

import numpy as np

from tamp_ocp.domains.observations import entry_scales, named_slices
from tamp_ocp.domains.pick2d.layout import N_TARGETS
from tamp_ocp.domains.pick2d.sim import Pick2DState


def observation_slices(n_objects: int, lidar_rays: int = 39) -> dict[str, slice]:
    return named_slices([("goal", n_objects * N_TARGETS), ("grip_to_obj", 2 * n_objects), ("obj_to_targ", 2 * n_objects),
                         ("grip_to_targ", 2 * N_TARGETS), ("heading", 2), ("gripper", 1), ("velocity", 3), ("lidar", lidar_rays)])


# typical magnitude of each slice, so that the policies see inputs of order one (PolicySpec.obs_scale)
SLICE_SCALES = {"goal": 1.0, "grip_to_obj": 5.0, "obj_to_targ": 5.0, "grip_to_targ": 5.0, "heading": 1.0, "gripper": 0.5,
                "velocity": 4.0, "lidar": 5.0}
DISPLACEMENT_SCALE = 5.0  # m: stage-1 parameters are displacements
# m: stage 2 also sees tanh(params / 0.5), so the last decimetres of an approach or a transfer are of order one.
# Offline, the same 119k-row 1-object D_motion, task net, 30k steps and 200 held-out problems: 0.99 success with
# it, 0.955 without (the motion loss 0.029 against 0.051)
FINE_DISPLACEMENT_SCALE = 0.5
# slices the task net also sees as tanh(entry / FINE_DISPLACEMENT_SCALE) (PolicySpec.obs_fine_scale): where an
# object sits relative to the grip and to its goal decides transfer → place and which object is done. Offline, a
# 2-object run's D_task and D_neg, 30k steps, the same motion net, 200 held-out problems: 0.215 success against
# 0.135 (1 object: 0.99 against 1.00). Stage 2 given them too: 0.18 against 0.32 on 60 problems
FINE_SLICES = ("grip_to_obj", "obj_to_targ")


def observation_scale(n_objects: int, lidar_rays: int = 39) -> np.ndarray:
    """(obs_dim,) scale of each observation entry (m, m/s, rad/s as the entry's units)."""
    return entry_scales(observation_slices(n_objects, lidar_rays), SLICE_SCALES)


def observation_fine_scale(n_objects: int, lidar_rays: int = 39) -> np.ndarray:
    """(obs_dim,) fine scale of each observation entry (m), 0 where the entry has none: :data:`FINE_SLICES` at
    :data:`FINE_DISPLACEMENT_SCALE` (the task net's, ``PolicySpec.obs_fine_scale``)."""
    return entry_scales(observation_slices(n_objects, lidar_rays), {name: FINE_DISPLACEMENT_SCALE if name in FINE_SLICES else 0.0
                                                                    for name in SLICE_SCALES})


def observation(state: Pick2DState) -> np.ndarray:
    if state.lidar is None:
        raise ValueError("observation() needs the LIDAR: read the state with sim.state(with_lidar=True)")
    n = state.n_objects
    goal = np.zeros((n, N_TARGETS))
    goal[np.arange(n), state.goal] = 1.0
    x, y, yaw = state.robot[:3]
    c, s = np.cos(yaw), np.sin(yaw)
    world_to_robot = np.array([[c, s], [-s, c]])  # rows: the robot's x and y axes in the world

    def local(v: np.ndarray) -> np.ndarray:  # (k, 2) world-axes vectors → robot frame
        return v @ world_to_robot.T

    grip = np.array([x, y]) + state.layout.robot.grip_offset * np.array([c, s])
    return np.concatenate([goal.ravel(), local(state.objects - grip).ravel(), local(state.targets[state.goal] - state.objects).ravel(),
                           local(state.targets - grip).ravel(), [c, s], state.robot[3:4],
                           local(state.robot_velocity[None, :2]).ravel(), state.robot_velocity[2:], state.lidar]).astype(np.float32)

"""Observation of the report for pick2d (state variant), a flat float32 vector with named slices:

``goal``        (n·8)  one-hot target of each object
``grip_to_obj`` (n·2)  world-frame displacement from the grip site to each object (m)
``obj_to_targ`` (n·2)  world-frame displacement from each object to its goal target (m)
``grip_to_targ`` (8·2) world-frame displacement from the grip site to every target (m)
``heading``     (2)    cos, sin of the robot yaw (the displacements are in the world frame)
``gripper``     (1)    finger half-opening (m)
``velocity``    (3)    robot x, y velocity (m/s) and yaw rate (rad/s)
``lidar``       (39)   ray distances (m)

Stage 1 of a motion policy can select e.g. ``grip_to_obj[i]``, or object i → target j as
``grip_to_targ[j] − grip_to_obj[i]``, exactly (an affine selection).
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


def observation_scale(n_objects: int, lidar_rays: int = 39) -> np.ndarray:
    """(obs_dim,) scale of each observation entry (m, m/s, rad/s as the entry's units)."""
    return entry_scales(observation_slices(n_objects, lidar_rays), SLICE_SCALES)


def observation(state: Pick2DState) -> np.ndarray:
    if state.lidar is None:
        raise ValueError("observation() needs the LIDAR: read the state with sim.state(with_lidar=True)")
    n = state.n_objects
    goal = np.zeros((n, N_TARGETS))
    goal[np.arange(n), state.goal] = 1.0
    x, y, yaw = state.robot[:3]
    grip = np.array([x, y]) + state.layout.robot.grip_offset * np.array([np.cos(yaw), np.sin(yaw)])
    return np.concatenate([goal.ravel(), (state.objects - grip).ravel(), (state.targets[state.goal] - state.objects).ravel(),
                           (state.targets - grip).ravel(),
                           [np.cos(yaw), np.sin(yaw)], state.robot[3:4], state.robot_velocity, state.lidar]).astype(np.float32)

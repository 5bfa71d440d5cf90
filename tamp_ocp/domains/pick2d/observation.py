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
from tamp_ocp.errors import ConfigError
from tamp_ocp.domains.pick2d.symbolic import (AT_RADII, COVERS_RADII, GRASP_MARGIN, IN_GRIPPER_HALF_DEPTH, IN_GRIPPER_HALF_WIDTH, OVER_RADII,
                                              SETTLED_SPEED, retreat_distance)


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


def observation_fine_scale(n_objects: int, lidar_rays: int = 39, fine_scales: dict[str, float] | None = None) -> np.ndarray:
    """(obs_dim,) fine scale of each observation entry (m), 0 where the entry has none: ``fine_scales`` per slice
    name (default: the task net's, :data:`FINE_SLICES` at :data:`FINE_DISPLACEMENT_SCALE`)."""
    if fine_scales is None:
        fine_scales = dict.fromkeys(FINE_SLICES, FINE_DISPLACEMENT_SCALE)
    unknown = sorted(set(fine_scales) - set(SLICE_SCALES))
    if unknown:
        raise ConfigError("domain.motion_fine_inputs", unknown, sorted(SLICE_SCALES), hint="keys are observation slices, values their fine scale in m")
    if any(not float(v) > 0 for v in fine_scales.values()):
        raise ConfigError("domain.motion_fine_inputs", dict(fine_scales), "scales > 0 (m)", hint="e.g. {lidar: 1.0}")
    return entry_scales(observation_slices(n_objects, lidar_rays), {name: float(fine_scales.get(name, 0.0)) for name in SLICE_SCALES})


def predicate_tests(n_objects: int, layout, lidar_rays: int = 39) -> list[dict]:
    """The geometric tests of the predicates of symbolic.py on the observation, as ``PolicySpec.obs_tests``
    (plain dicts): per object i, its grip-frame depth and width within the fingers' box and its distance from the
    grip beyond the retreat distance; its distance from its goal target within over / at / covers; its distance
    from every target within covers; then the fingers closed enough to hold, and the robot still. The predicates
    are conjunctions of these and of ``in_gripper`` (e.g. holding = depth ∧ width ∧ closed), which the net composes.
    2 objects: 30 tests."""
    sl = observation_slices(n_objects, lidar_rays)
    g_obj, o_targ, g_targ = sl["grip_to_obj"].start, sl["obj_to_targ"].start, sl["grip_to_targ"].start
    r = layout.object_radius
    tests = []
    for i in range(n_objects):
        grip_to_obj = g_obj + 2 * i
        tests += [dict(offset=grip_to_obj, width=1, bound=IN_GRIPPER_HALF_DEPTH), dict(offset=grip_to_obj + 1, width=1, bound=IN_GRIPPER_HALF_WIDTH),
                  dict(offset=grip_to_obj, width=2, bound=retreat_distance(layout), above=True)]
        tests += [dict(offset=o_targ + 2 * i, width=2, bound=k * r) for k in (OVER_RADII, AT_RADII, COVERS_RADII)]
        tests += [dict(offset=g_targ + 2 * j, width=2, bound=COVERS_RADII * r, minus=grip_to_obj) for j in range(N_TARGETS)]
    tests += [dict(offset=sl["gripper"].start, width=1, bound=r + GRASP_MARGIN), dict(offset=sl["velocity"].start, width=2, bound=SETTLED_SPEED)]
    return tests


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

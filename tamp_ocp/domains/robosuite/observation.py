"""The report's robosuite observation: joint angles, and for each active object the translation and
axis-angle rotation from the gripper to it, plus what stage 1 selects for the carrying actions (the
translation from the gripper to the object's compartment) and the goal (each object's bin, one-hot).

Layout (n active objects): q (7) | gripper command (1) | finger gap (1) | grip_to_obj (3n, world axes, m) |
obj_rot (3n, rad, object rotation in the grip frame) | grip_to_bin (3n, m) | goal (4n)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from tamp_ocp.domains.observations import entry_scales, named_slices
from tamp_ocp.domains.robosuite.layout import BIN_OF, BIN_WALL_TOP, OBJECTS, compartment_centre
from tamp_ocp.domains.robosuite.sim import RobosuiteState

BIN_POINT_HEIGHT = BIN_WALL_TOP + 0.1  # the point above each compartment that grip_to_bin refers to


def observation_slices(n: int) -> dict[str, slice]:
    return named_slices([("q", 7), ("gripper", 1), ("finger_gap", 1), ("grip_to_obj", 3 * n), ("obj_rot", 3 * n), ("grip_to_bin", 3 * n),
                         ("goal", len(OBJECTS) * n)])


# typical magnitude of each slice (PolicySpec.obs_scale): the translations are tenths of a metre, the finger gap cm
SLICE_SCALES = {"q": 1.0, "gripper": 1.0, "finger_gap": 0.04, "grip_to_obj": 0.3, "obj_rot": 1.0, "grip_to_bin": 0.3, "goal": 1.0}
TRANSLATION_SCALE = 0.3  # m: stage-1 parameters are translations


def observation_scale(n: int) -> np.ndarray:
    """(obs_dim,) scale of each observation entry (rad, m as the entry's units)."""
    return entry_scales(observation_slices(n), SLICE_SCALES)


def observation(state: RobosuiteState) -> np.ndarray:
    n = state.n_objects
    to_obj, rot, to_bin, goal = [], [], [], np.zeros((n, len(OBJECTS)))
    for i, o in enumerate(state.names):
        to_obj.append(state.object_centre(i) - state.grip_pos)
        rot.append(pin.log3(state.grip_rot.T @ state.object_rot(i)))
        to_bin.append(np.r_[compartment_centre(o), BIN_POINT_HEIGHT] - state.grip_pos)
        goal[i, BIN_OF[o]] = 1.0
    return np.concatenate([state.robot[:7], [state.robot[7], state.finger_gap], np.ravel(to_obj), np.ravel(rot),
                           np.ravel(to_bin), goal.ravel()]).astype(np.float32)

"""The report's robosuite observation: joint angles, the finger gap and its rate (robosuite's own proprioception
has the gripper's joint velocities too), and for each active object the translation and
rotation from the gripper to it, plus what stage 1 selects for the carrying actions (the translation from the
gripper to the object's compartment) and the goal (each object's bin, one-hot).

Layout (n active objects): q (7) | gripper command (1) | finger gap (1) | finger gap rate (1) | grip_to_obj (3n, world axes, m) |
obj_axes (9n: the object's x, y and z axes in the grip frame, the columns of R_gripᵀ R_obj) | grip_to_bin (3n, m) |
goal (4n).

Two departures from the report, each a discontinuity or a shortcut found in the data:

- The rotation is the object's axes, not axis-angle. With the gripper pointing down over an upright object the
  relative rotation is a half-turn, where ``log3`` is ambiguous: 1 mrad of tilt flips its three values between
  about (3.13, 0.24, 0) and (−3.13, −0.24, 0) (STACK.md, gotcha 11). The axes are continuous everywhere.
- Stage 2 does not see the last gripper command (``PolicySpec.motion_masked_obs``). Its label is the next command,
  which differs from it only at the one step per grasp or release where it switches: a network that copies the
  input is right on 99 % of the rows and learns to close late or never. The task net sees it: the 99.5 % policy
  of 17cff36 did (docs/notes/learning_robosuite.md#execution-noise-trainextensionsexecution_noise); its
  shortcut, switching to carrying when the close began, came from the labels (``holding`` held from the close
  command on: docs/notes/learning_robosuite.md#holding-once-the-fingers-have-stopped)."""

from __future__ import annotations

import numpy as np

from tamp_ocp.domains.observations import entry_scales, named_slices
from tamp_ocp.domains.robosuite.layout import BIN_OF, BIN_WALL_TOP, OBJECTS, compartment_centre
from tamp_ocp.domains.robosuite.sim import RobosuiteState

BIN_POINT_HEIGHT = BIN_WALL_TOP + 0.1  # the point above each compartment that grip_to_bin refers to


def observation_slices(n: int) -> dict[str, slice]:
    return named_slices([("q", 7), ("gripper", 1), ("finger_gap", 1), ("finger_gap_rate", 1), ("grip_to_obj", 3 * n), ("obj_axes", 9 * n),
                         ("grip_to_bin", 3 * n), ("goal", len(OBJECTS) * n)])


# typical magnitude of each slice (PolicySpec.obs_scale): the translations are tenths of a metre, the finger gap cm,
# its rate cm per control step
SLICE_SCALES = {"q": 1.0, "gripper": 1.0, "finger_gap": 0.04, "finger_gap_rate": 0.05, "grip_to_obj": 0.3, "obj_axes": 1.0, "grip_to_bin": 0.3, "goal": 1.0}
TRANSLATION_SCALE = 0.3  # m: stage-1 parameters are translations
# m: stage 2 also sees tanh(parameter / this) (PolicySpec.param_fine_scale), so that the last centimetres before a
# grasp or a release, where it is decided, are of order one too (scaled by TRANSLATION_SCALE alone they are 0.03)
FINE_TRANSLATION_SCALE = 0.03


def observation_scale(n: int) -> np.ndarray:
    """(obs_dim,) scale of each observation entry (rad, m as the entry's units)."""
    return entry_scales(observation_slices(n), SLICE_SCALES)


def object_axes(grip_rot: np.ndarray, object_rot: np.ndarray) -> np.ndarray:
    """(9,) the object's x, y and z axes in the grip frame (the columns of R_gripᵀ R_obj, one after another):
    continuous in both rotations, where the axis-angle of the same relative rotation is not."""
    return (grip_rot.T @ object_rot).T.ravel()


def observation(state: RobosuiteState) -> np.ndarray:
    n = state.n_objects
    to_obj, axes, to_bin, goal = [], [], [], np.zeros((n, len(OBJECTS)))
    for i, o in enumerate(state.names):
        to_obj.append(state.object_centre(i) - state.grip_pos)
        axes.append(object_axes(state.grip_rot, state.object_rot(i)))
        to_bin.append(np.r_[compartment_centre(o), BIN_POINT_HEIGHT] - state.grip_pos)
        goal[i, BIN_OF[o]] = 1.0
    return np.concatenate([state.robot[:7], [state.robot[7], state.finger_gap, state.finger_gap_rate], np.ravel(to_obj), np.ravel(axes),
                           np.ravel(to_bin), goal.ravel()]).astype(np.float32)

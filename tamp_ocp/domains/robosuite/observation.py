"""The report's robosuite observation: joint angles, the finger gap and its rate (robosuite's own proprioception
has the gripper's joint velocities too), and for each active object the translation and
rotation from the gripper to it, plus what stage 1 selects for the carrying actions (the translation from the
gripper to the object's compartment) and the goal (each object's bin, one-hot).

Layout (n active objects): q (7) | gripper command (1) | finger gap (1) | finger gap rate (1) | grip_to_obj (3n, world axes, m) |
obj_lines (12n: the x and z axes of the object's collision primitive in the grip frame, each as a line: the upper
triangles of x xᵀ and z zᵀ; a cylinder's x entries are 0) | grip_to_bin (3n, m) | goal (4n).

Three departures from the report, each a discontinuity, an ambiguity or a shortcut found in the data:

- The rotation is not axis-angle. With the gripper pointing down over an upright object the relative rotation is a
  half-turn, where ``log3`` is ambiguous: 1 mrad of tilt flips its three values between about (3.13, 0.24, 0) and
  (−3.13, −0.24, 0) (STACK.md, gotcha 11). The lines are continuous everywhere.
- The rotation is seen only up to the primitive's symmetries (:func:`object_lines`): a box turned half a turn about
  any of its axes is the same box, and the expert grasps it the same way (``grasp_rotations`` takes the narrow axis
  as a line), but its signed axes differ. With the signed axes (R_gripᵀ R_obj) the 2-object policy of 2824dea
  changed its outcome on 20 of 50 held-out problems when every yaw was turned by π, against 2 of 50 for ±0.01 rad;
  with the lines, 0 of 50 (docs/notes/learning_robosuite.md#the-objects-symmetry).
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
    return named_slices([("q", 7), ("gripper", 1), ("finger_gap", 1), ("finger_gap_rate", 1), ("grip_to_obj", 3 * n), ("obj_lines", 12 * n),
                         ("grip_to_bin", 3 * n), ("goal", len(OBJECTS) * n)])


# typical magnitude of each slice (PolicySpec.obs_scale): the translations are tenths of a metre, the finger gap cm,
# its rate cm per control step
SLICE_SCALES = {"q": 1.0, "gripper": 1.0, "finger_gap": 0.04, "finger_gap_rate": 0.05, "grip_to_obj": 0.3, "obj_lines": 1.0, "grip_to_bin": 0.3, "goal": 1.0}
TRANSLATION_SCALE = 0.3  # m: stage-1 parameters are translations
# m: stage 2 also sees tanh(parameter / this) (PolicySpec.param_fine_scale), so that the last centimetres before a
# grasp or a release, where it is decided, are of order one too (scaled by TRANSLATION_SCALE alone they are 0.03)
FINE_TRANSLATION_SCALE = 0.03


def observation_scale(n: int) -> np.ndarray:
    """(obs_dim,) scale of each observation entry (rad, m as the entry's units)."""
    return entry_scales(observation_slices(n), SLICE_SCALES)


_UPPER = np.triu_indices(3)


def object_lines(grip_rot: np.ndarray, primitive_rot: np.ndarray, kind: str) -> np.ndarray:
    """(12,) the collision primitive's x and z axes in the grip frame as lines, the upper triangles (xx, xy, xz, yy,
    yz, zz) of a aᵀ for each: invariant under the primitive's symmetries (a box's half-turns about its axes, a
    cylinder's turns about its z axis, whose x entries are 0), continuous in both rotations. ``primitive_rot`` (3, 3)
    is the primitive's world rotation (body rotation @ ``ObjectShape.rot_in_body``); y's line is I − x xᵀ − z zᵀ."""
    R = grip_rot.T @ primitive_rot
    x = np.outer(R[:, 0], R[:, 0])[_UPPER] if kind == "box" else np.zeros(6)
    return np.concatenate([x, np.outer(R[:, 2], R[:, 2])[_UPPER]])


def primitive_axes(lines: np.ndarray, kind: str) -> np.ndarray:
    """(3, 3) a rotation whose columns are the primitive's axes in the grip frame, from its :func:`object_lines` (12,):
    one of the rotations the lines cannot tell apart (each axis up to its sign; a cylinder's x any direction across its
    axis), so ``object_lines`` of it gives ``lines`` back."""
    def axis(entries: np.ndarray) -> np.ndarray:
        M = np.zeros((3, 3))
        M[_UPPER] = entries
        M = M + np.triu(M, 1).T  # a aᵀ
        k = int(np.argmax(np.diag(M)))
        return M[:, k] / np.sqrt(M[k, k])  # a column of a aᵀ is a_k · a

    z = axis(lines[6:])
    x = axis(lines[:6]) if kind == "box" else np.cross(z, np.eye(3)[int(np.argmin(np.abs(z)))])
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def observation(state: RobosuiteState) -> np.ndarray:
    n = state.n_objects
    to_obj, lines, to_bin, goal = [], [], [], np.zeros((n, len(OBJECTS)))
    for i, o in enumerate(state.names):
        to_obj.append(state.object_centre(i) - state.grip_pos)
        lines.append(object_lines(state.grip_rot, state.object_rot(i) @ state.shapes[i].rot_in_body, state.shapes[i].kind))
        to_bin.append(np.r_[compartment_centre(o), BIN_POINT_HEIGHT] - state.grip_pos)
        goal[i, BIN_OF[o]] = 1.0
    return np.concatenate([state.robot[:7], [state.robot[7], state.finger_gap, state.finger_gap_rate], np.ravel(to_obj), np.ravel(lines),
                           np.ravel(to_bin), goal.ravel()]).astype(np.float32)

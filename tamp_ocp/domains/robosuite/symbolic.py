"""Symbolic domain of robosuite PickPlace: predicates with their ``holds`` tests on :class:`RobosuiteState`
and the report's four actions moveto / grasp / moveholding / putdown.

- ``ready(o)``: the open gripper is above o, pointing down, centred on it, its fingers across o's narrow side;
- ``holding(o)``: the closed fingers hold o (they stopped on it, and o is between them): not yet while they close,
  which takes 4–6 control steps after the command;
- ``lifted(o)``: o's bottom is above the bin walls and LIFT_CLEARANCE above the tops of the other objects not yet in
  their bins, so that it can be carried sideways (grasp ends with it: a task policy that switched to carrying once the
  fingers had closed dragged o along bin1's floor, and one that switched with the milk below the cereal's top knocked
  the cereal over);
- ``overbin(o)``: o is held above its compartment of bin2;
- ``inbin(o)``: robosuite's own ``objects_in_bins`` (o in its compartment, the gripper away from it).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from tamp_ocp.domains.robosuite.layout import BIN_SIZE, BIN_WALL_TOP, compartment_centre
from tamp_ocp.domains.robosuite.sim import RobosuiteState
from tamp_ocp.task import ActionSchema, Atom, ForallWhen, Predicate, Problem, SymbolicDomain, lit, neg

# the grasp's tolerances: a policy that switched to grasp 3–3.4 cm off the object's axis or with the fingers 39–49°
# off its narrow side never held it (docs/notes/learning_robosuite.md#holding-once-the-fingers-have-stopped)
READY_XY = 0.015  # m: grip site within this of the object's vertical axis
READY_YAW = 0.15  # rad: the fingers' closing axis within this of the object's narrowest horizontal axis
READY_HEIGHT = (0.03, 0.25)  # m: grip site this far above the object's top
CLOSED_GAP = -0.015  # finger gap (m) below which the fingers closed on nothing
# m/s: the opening changes slower than this once the fingers have stopped on an object. Measured over the expert's
# grasps of the four objects: 32–106 mm/s while they close, at most 23 mm/s (the bread's slow squeeze) and
# mostly under 3 mm/s after (docs/notes/learning_robosuite.md#holding-once-the-fingers-have-stopped)
FINGERS_STILL = 0.02
# m: a lifted object's bottom clears the other objects' tops by this (docs/notes/learning_robosuite.md)
LIFT_CLEARANCE = 0.01


def index(state: RobosuiteState, o: str) -> int:
    return state.names.index(o)


def top(state: RobosuiteState, o: str) -> float:
    i = index(state, o)
    return float(state.object_centre(i)[2] + state.shapes[i].half_height(state.object_rot(i)))


def bottom(state: RobosuiteState, o: str) -> float:
    i = index(state, o)
    return float(state.object_centre(i)[2] - state.shapes[i].half_height(state.object_rot(i)))


def clear_height(state: RobosuiteState, o: str) -> float:
    """Height (m, world z) o's bottom must reach to be carried sideways: the bin walls' top, and LIFT_CLEARANCE
    above the top of every other object not in its compartment."""
    return max([BIN_WALL_TOP] + [top(state, x) + LIFT_CLEARANCE for x in state.names if x != o and not inbin(state, x)])


def object_in_grip(state: RobosuiteState, o: str) -> np.ndarray:
    """Object centre (3,) in the grip-site frame (m)."""
    return state.grip_rot.T @ (state.object_centre(index(state, o)) - state.grip_pos)


def narrow_axis(state: RobosuiteState, o: str) -> np.ndarray | None:
    """World direction (3,) of o's narrowest roughly horizontal axis (its box axis with the least half extent among
    those within 45° of flat; the first axis if none), or None for a cylinder (any horizontal direction)."""
    i = index(state, o)
    sh = state.shapes[i]
    if sh.kind == "cylinder":
        return None
    R = state.object_rot(i) @ sh.rot_in_body
    horizontal = [k for k in range(3) if abs(R[2, k]) < 0.7]
    return R[:, min(horizontal, key=lambda k: sh.half[k]) if horizontal else 0]


def finger_misalignment(state: RobosuiteState, o: str) -> float:
    """Angle (rad, 0 … π/2) about the vertical between the fingers' closing axis (the grip site's x axis) and o's
    narrow axis (:func:`narrow_axis`); 0 for a cylinder."""
    a = narrow_axis(state, o)
    if a is None:
        return 0.0
    f = state.grip_rot[:, 0]
    angle = np.arctan2(f[1], f[0]) - np.arctan2(a[1], a[0])
    return float(abs((angle + np.pi / 2) % np.pi - np.pi / 2))


def gripper_down(state: RobosuiteState, tol: float = 0.25) -> bool:
    return bool(state.grip_rot[2, 2] <= -np.cos(tol))


def ready(state: RobosuiteState, o: str, yaw_tolerance: float = READY_YAW) -> bool:
    """The open gripper pointing down over o, centred within READY_XY, READY_HEIGHT above its top, its fingers'
    closing axis within ``yaw_tolerance`` (rad) of o's narrow side."""
    i = index(state, o)
    dxy = np.linalg.norm(state.grip_pos[:2] - state.objects[i, :2])
    above = state.grip_pos[2] - top(state, o)
    return bool(state.robot[7] < 0 and gripper_down(state) and dxy <= READY_XY and READY_HEIGHT[0] <= above <= READY_HEIGHT[1]
                and finger_misalignment(state, o) <= yaw_tolerance)


def between_fingers(state: RobosuiteState, o: str) -> bool:
    """o's centre within 5 cm of the grip site's axis, from 3 cm behind the site to 12 cm out of the hand."""
    local = object_in_grip(state, o)
    return bool(np.linalg.norm(local[:2]) <= 0.05 and -0.03 <= local[2] <= 0.12)  # the site's z points out of the hand


def holding(state: RobosuiteState, o: str) -> bool:
    still = abs(state.finger_gap_rate) <= FINGERS_STILL
    return bool(state.robot[7] > 0 and state.finger_gap > CLOSED_GAP and still and between_fingers(state, o))


def handempty(state: RobosuiteState) -> bool:
    return not any(holding(state, o) for o in state.names)


def lifted(state: RobosuiteState, o: str) -> bool:
    """o's bottom at :func:`clear_height` or above."""
    return bottom(state, o) >= clear_height(state, o)


def overbin(state: RobosuiteState, o: str) -> bool:
    i = index(state, o)
    d = np.abs(state.objects[i, :2] - compartment_centre(o))
    inside = d[0] <= BIN_SIZE[0] / 4 - 0.04 and d[1] <= BIN_SIZE[1] / 4 - 0.04
    return bool(inside and holding(state, o) and state.objects[i, 2] > BIN_WALL_TOP)


def inbin(state: RobosuiteState, o: str) -> bool:
    return bool(state.in_bin[index(state, o)])


def make_domain(ready_yaw: float | None = None) -> SymbolicDomain:
    """The symbolic domain; ``ready_yaw``: the yaw tolerance of ``ready`` (rad; None: READY_YAW)."""
    OBJ = "obj"
    tolerance = READY_YAW if ready_yaw is None else float(ready_yaw)
    predicates = {
        "handempty": Predicate("handempty", (), handempty, doc="no object is held"),
        "ready": Predicate("ready", (("?o", OBJ),), partial(ready, yaw_tolerance=tolerance), doc="open gripper above o, pointing down"),
        "holding": Predicate("holding", (("?o", OBJ),), holding, doc="o between the closed fingers"),
        "lifted": Predicate("lifted", (("?o", OBJ),), lifted, doc="o's bottom above the bin walls and the other objects"),
        "overbin": Predicate("overbin", (("?o", OBJ),), overbin, doc="o held above its compartment"),
        "inbin": Predicate("inbin", (("?o", OBJ),), inbin, doc="o in its compartment (robosuite's objects_in_bins)"),
    }
    actions = {
        "moveto": ActionSchema(
            "moveto", (("?o", OBJ),), pre=(lit("handempty"), neg("inbin", "?o")), post=(lit("ready", "?o"),),
            conditional=(ForallWhen("?x", OBJ, Atom("ready", ("?x",)), (neg("ready", "?x"),)),),
            horizon=24, doc="move the open gripper above o, pointing down, fingers across o's narrow side"),
        "grasp": ActionSchema(
            "grasp", (("?o", OBJ),), pre=(lit("handempty"), lit("ready", "?o")),
            post=(lit("holding", "?o"), lit("lifted", "?o"), neg("handempty"), neg("ready", "?o")),
            horizon=17, doc="descend, close the fingers, lift"),
        "moveholding": ActionSchema(
            "moveholding", (("?o", OBJ),), pre=(lit("holding", "?o"),), mid=(lit("holding", "?o"),),
            post=(lit("holding", "?o"), lit("overbin", "?o")), horizon=24, doc="carry o above its compartment"),
        "putdown": ActionSchema(
            "putdown", (("?o", OBJ),), pre=(lit("holding", "?o"), lit("overbin", "?o")),
            post=(lit("inbin", "?o"), lit("handempty"), neg("holding", "?o"), neg("lifted", "?o"), neg("overbin", "?o")),
            horizon=16, doc="lower o into the compartment, open, retreat upwards"),
    }
    return SymbolicDomain("robosuite_pickplace", (OBJ,), predicates, actions)


def task_problem(domain: SymbolicDomain, names: tuple[str, ...], init: frozenset) -> Problem:
    return Problem(domain, {n: "obj" for n in names}, init, tuple(lit("inbin", n) for n in names), name="pickplace")

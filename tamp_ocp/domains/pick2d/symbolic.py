"""Symbolic domain of pick2d: predicates with their ``holds`` tests on :class:`Pick2DState`, and the three
action schemas moveto_and_grasp / transfer / place_and_retreat (knots 20 / 20 / 7 as in the authors' code).

Discovered facts (from failed refinements, report §1.3.3): ``(obstructs ?b ?o)`` — object b is in the way of
grasping o — together with ``(blocked ?o)``. Grasping b clears what b obstructed.
"""

from __future__ import annotations

import numpy as np

from tamp_ocp.domains.pick2d.sim import Pick2DState
from tamp_ocp.task import ActionSchema, Atom, ForallWhen, Predicate, Problem, SymbolicDomain, lit, neg


def obj_index(name: str) -> int:
    return int(name[3:])


def targ_index(name: str) -> int:
    return int(name[4:])


def object_in_robot_frame(state: Pick2DState, o: str) -> np.ndarray:
    """Object centre in the robot's frame, relative to the grip site (m)."""
    x, y, yaw = state.robot[:3]
    d = state.objects[obj_index(o)] - np.array([x, y])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * d[0] + s * d[1] - state.layout.robot.grip_offset, -s * d[0] + c * d[1]])


# m: the box about the grip site (robot frame: along the heading, across it) an object's centre lies in between the
# fingers, and how far beyond its radius the finger half-opening may be for a grasp
IN_GRIPPER_HALF_DEPTH, IN_GRIPPER_HALF_WIDTH, GRASP_MARGIN = 0.2, 0.15, 0.05
# object centre → target distances, in object radii: over (held, for a release), at (the success test), covers
OVER_RADII, AT_RADII, COVERS_RADII = 0.5, 1.0, 2.0


def in_gripper(state: Pick2DState, o: str) -> bool:
    local = object_in_robot_frame(state, o)
    return abs(local[0]) <= IN_GRIPPER_HALF_DEPTH and abs(local[1]) <= IN_GRIPPER_HALF_WIDTH


def holding(state: Pick2DState, o: str) -> bool:
    return in_gripper(state, o) and state.robot[3] <= state.layout.object_radius + GRASP_MARGIN


def handempty(state: Pick2DState) -> bool:
    return not any(holding(state, f"obj{i}") for i in range(state.n_objects))


def retreat_distance(layout) -> float:
    """Finger reach (finger end − grip offset, 0.4 m) + the object radius + 0.1 m = 0.8 m (m)."""
    return layout.robot.finger_end - layout.robot.grip_offset + layout.object_radius + 0.1


def retreated(state: Pick2DState, o: str) -> bool:
    """The fingers are clear of o: its centre is at least :func:`retreat_distance` (0.8 m) from the grip site.
    place_and_retreat backs the grip site 1.0 m away."""
    return bool(np.linalg.norm(object_in_robot_frame(state, o)) >= retreat_distance(state.layout))


def at(state: Pick2DState, o: str, t: str) -> bool:
    """Released on the target: ‖p_obj − p_targ‖ ≤ r_obj (the success test) and not in the gripper."""
    close = np.linalg.norm(state.objects[obj_index(o)] - state.targets[targ_index(t)]) <= AT_RADII * state.layout.object_radius
    return bool(close and not in_gripper(state, o))


# m/s: the planar speed below which the robot counts as still for a release. The planner's transfers end with
# still knots (place starts at 0.04–0.09 m/s on seeds 7–9); released at speed, an object slides on: a learnt
# transfer that reached targ3 at about 4 m/s and placed at once left it 0.39 m away (beyond the success radius).
# Near misses (an object 0.3–0.6 m from its target) ended 24 of a 2-object policy's 49 failures on 200 problems
SETTLED_SPEED = 0.5


def over(state: Pick2DState, o: str, t: str) -> bool:
    """Held, still (planar speed ≤ SETTLED_SPEED), with its centre within half a radius of the target (margin
    for the release): where opening the fingers leaves o on t."""
    close = np.linalg.norm(state.objects[obj_index(o)] - state.targets[targ_index(t)]) <= OVER_RADII * state.layout.object_radius
    still = np.linalg.norm(state.robot_velocity[:2]) <= SETTLED_SPEED
    return bool(close and still and holding(state, o))


def covers(state: Pick2DState, o: str, t: str) -> bool:
    """o, not in the gripper, lies within two radii of t (on it, or beside it where it is in the way of a place)."""
    close = np.linalg.norm(state.objects[obj_index(o)] - state.targets[targ_index(t)]) <= COVERS_RADII * state.layout.object_radius
    return bool(close and not in_gripper(state, o))


def occupied(state: Pick2DState, t: str) -> bool:
    """Some object covers t."""
    return any(covers(state, f"obj{i}", t) for i in range(state.n_objects))


def make_domain() -> SymbolicDomain:
    OBJ, TARG = "obj", "targ"
    predicates = {
        "handempty": Predicate("handempty", (), handempty, doc="no object is held"),
        "holding": Predicate("holding", (("?o", OBJ),), holding, doc="o between the closed fingers"),
        "over": Predicate("over", (("?o", OBJ), ("?t", TARG)), over, doc="o held still above t"),
        "at": Predicate("at", (("?o", OBJ), ("?t", TARG)), at, doc="o released on t"),
        "covers": Predicate("covers", (("?o", OBJ), ("?t", TARG)), covers, doc="o lies on or beside t"),
        "occupied": Predicate("occupied", (("?t", TARG),), occupied, doc="some object covers t"),
        "retreated": Predicate("retreated", (("?o", OBJ),), retreated, doc="the fingers are clear of o"),
        "obstructs": Predicate("obstructs", (("?b", OBJ), ("?o", OBJ)), discovered=True, doc="b is in the way of grasping o"),
        "blocked": Predicate("blocked", (("?o", OBJ),), discovered=True, doc="something is in the way of grasping o"),
    }
    actions = {
        "moveto_and_grasp": ActionSchema(
            "moveto_and_grasp", (("?o", OBJ),),
            pre=(lit("handempty"), neg("blocked", "?o")),
            post=(lit("holding", "?o"), neg("handempty"), neg("retreated", "?o")),
            # grasping o frees the targets it covers; without covers, an object released beside its own target
            # left the target occupied for ever and the problem unsolvable
            conditional=(ForallWhen("?t", TARG, Atom("at", ("?o", "?t")), (neg("at", "?o", "?t"), neg("occupied", "?t"))),
                         ForallWhen("?t", TARG, Atom("covers", ("?o", "?t")), (neg("covers", "?o", "?t"), neg("occupied", "?t"))),
                         ForallWhen("?x", OBJ, Atom("obstructs", ("?o", "?x")), (neg("obstructs", "?o", "?x"), neg("blocked", "?x")))),
            horizon=20, doc="drive to o, enter it between the open fingers, close them"),
        "transfer": ActionSchema(
            "transfer", (("?o", OBJ), ("?t", TARG)),
            pre=(lit("holding", "?o"), neg("occupied", "?t")),
            mid=(lit("holding", "?o"),),
            post=(lit("over", "?o", "?t"), lit("holding", "?o")),
            horizon=20, doc="carry o until its centre is over t"),
        "place_and_retreat": ActionSchema(
            "place_and_retreat", (("?o", OBJ), ("?t", TARG)),
            pre=(lit("holding", "?o"), lit("over", "?o", "?t")),
            # retreated: until the fingers are clear the task policy keeps placing (Alg. 4 rejects an earlier
            # switch, and the planner's rows label the whole retreat place), so the next approach starts clear of the
            # object just placed instead of driving the fingers through it
            post=(lit("at", "?o", "?t"), lit("covers", "?o", "?t"), lit("occupied", "?t"), lit("handempty"), neg("holding", "?o"), neg("over", "?o", "?t"),
                  lit("retreated", "?o")),
            horizon=7, doc="open the fingers and back away"),
    }
    return SymbolicDomain("pick2d", (OBJ, TARG), predicates, actions)


def objects_of(n_objects: int, n_targets: int) -> dict[str, str]:
    return {**{f"obj{i}": "obj" for i in range(n_objects)}, **{f"targ{j}": "targ" for j in range(n_targets)}}


def goal_literals(goal: np.ndarray) -> tuple:
    return tuple(lit("at", f"obj{i}", f"targ{int(t)}") for i, t in enumerate(goal))


def task_problem(domain: SymbolicDomain, init: frozenset, goal: np.ndarray, n_targets: int, name: str = "pick2d") -> Problem:
    return Problem(domain, objects_of(len(goal), n_targets), init, goal_literals(goal), name=name)

"""The order in which a task plan handles the objects (``domain.plan_order``; not in the report).

Fast Downward returns one of the equally short plans, and on pick2d that is nearly always the objects in index order
(obj0 first in 86 % of a 60-minute 2-object run's planner rows). Where the other object lies across the straight way
from the robot to the object, or from the object to its target, the planner's trajectory goes around it, but those
demonstrations are rare (139 of 79.6k grasp rows of such a run have the other object within 0.6 m of the straight
way ahead) and the motion policy drives through or pushes the object: 10 of the 12 failures of a 94.0 % hour were among
the 63 of 200 held-out problems with such a leg in one order, and only 1 of them has one in both orders.

``unblocked_legs`` permutes the plan's per-object blocks (from a ``moveto_and_grasp`` to the next one) to the order
whose straight legs intrude least into :data:`LEG_CLEARANCE` of the other objects: the planner's order stays unless
another order's legs intrude less (a quarter of the 2-object problems change order). Only orders that the symbolic
domain accepts are considered (:func:`~tamp_ocp.task.validate`), so e.g. an object lying on another's target still
goes first; equal costs keep the planner's order.
"""

from __future__ import annotations

from itertools import permutations

import numpy as np

from tamp_ocp.domains.pick2d.layout import TARGETS
from tamp_ocp.domains.pick2d.symbolic import obj_index
from tamp_ocp.errors import InvalidPlan
from tamp_ocp.task import GroundAction, Problem, validate

LEG_CLEARANCE = 1.2  # m between an object's centre and a straight leg: body radius 0.4 + object radius 0.3 + 0.5
INTRUSION_COST = 10.0  # cost per m a leg intrudes into LEG_CLEARANCE
LEG_START_SKIP = 1.0  # m: a leg's first metre is not checked (the object just released lies there)
MAX_BLOCKS = 5  # more blocks keep the planner's order (5! orders at most)


def leg_intrusion(point: np.ndarray, start: np.ndarray, end: np.ndarray, clearance: float = LEG_CLEARANCE, skip: float = LEG_START_SKIP) -> float:
    """How far (m) ``point`` (2,) lies inside ``clearance`` of the segment ``start`` → ``end`` (2,) beyond its first
    ``skip`` metres; 0 where it is farther."""
    d = end - start
    length = float(np.linalg.norm(d))
    if length <= skip:
        return 0.0
    t = np.clip(float((point - start) @ d) / length**2, skip / length, 1.0)
    return max(0.0, clearance - float(np.linalg.norm(point - (start + t * d))))


def straight_leg_cost(plan: list[GroundAction], robot_xy: np.ndarray, objects: np.ndarray) -> float:
    """:data:`INTRUSION_COST` times the :func:`leg_intrusion` of every other object, where it lies then, into each
    straight leg of ``plan`` from the robot at ``robot_xy`` (2,) with the objects at ``objects`` (n, 2): robot →
    object for each grasp, object → target for each transfer."""
    robot, objects = np.array(robot_xy, float), np.array(objects, float)
    cost = 0.0
    for action in plan:
        if action.name not in ("moveto_and_grasp", "transfer"):
            continue
        moving = obj_index(action.args[0])
        start = robot if action.name == "moveto_and_grasp" else objects[moving]
        end = objects[moving] if action.name == "moveto_and_grasp" else TARGETS[int(action.args[1].removeprefix("targ"))]
        others = [j for j in range(len(objects)) if j != moving]
        cost += INTRUSION_COST * sum(leg_intrusion(objects[j], start, end) for j in others)
        robot = end.copy()
        if action.name == "transfer":
            objects[moving] = end
    return cost


def blocks(plan: list[GroundAction]) -> tuple[list[GroundAction], list[list[GroundAction]]]:
    """(prefix, blocks): the actions before the first grasp (e.g. carrying an object already held), then the plan
    cut before every ``moveto_and_grasp``."""
    cuts = [i for i, a in enumerate(plan) if a.name == "moveto_and_grasp"]
    if not cuts:
        return list(plan), []
    return list(plan[:cuts[0]]), [list(plan[i:j]) for i, j in zip(cuts, cuts[1:] + [len(plan)])]


def order_by_unblocked_legs(problem: Problem, plan: list[GroundAction], robot_xy: np.ndarray, objects: np.ndarray) -> list[GroundAction]:
    """``plan`` with its blocks in the valid order of least :func:`straight_leg_cost` (the planner's on ties)."""
    prefix, parts = blocks(plan)
    if len(parts) < 2 or len(parts) > MAX_BLOCKS:
        return list(plan)
    best, best_cost = list(plan), straight_leg_cost(plan, robot_xy, objects)
    for order in permutations(range(len(parts))):
        candidate = prefix + [a for i in order for a in parts[i]]
        cost = straight_leg_cost(candidate, robot_xy, objects)
        if cost >= best_cost - 1e-9:
            continue
        try:
            validate(problem, candidate)
        except InvalidPlan:
            continue
        best, best_cost = candidate, cost
    return best

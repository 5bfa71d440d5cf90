"""domain.plan_order on pick2d: the task plan's objects in the order whose straight legs keep clear of the others."""

import numpy as np
import pytest

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import TARGETS, Pick2DProblem
from tamp_ocp.domains.pick2d.plan_order import leg_intrusion, straight_leg_cost
from tamp_ocp.envs import DomainEnv
from tamp_ocp.errors import ConfigError, InvalidPlan
from tamp_ocp.policy import PolicySpec
from tamp_ocp.tamp import plan_task
from tamp_ocp.task import GroundAction, make_planner, validate

# obj1 sits 0.1 m beside the straight way from the robot to obj0; taking obj1 first leaves every leg clear
BLOCKED = Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([[4.0, -5.0], [2.0, -5.1]]), np.array([3, 5]))


@pytest.fixture(scope="module")
def planner():
    return make_planner("fast_downward")


def segment_distance(p, a, b):
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def test_leg_intrusion_by_hand():
    a, b = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    assert leg_intrusion(np.array([2.0, 0.5]), a, b) == pytest.approx(1.2 - 0.5)
    assert leg_intrusion(np.array([2.0, 1.5]), a, b) == 0.0
    # the first metre is skipped: the nearest checked point is (1, 0), 0.806 m from (0.2, 0.1)
    assert leg_intrusion(np.array([0.2, 0.1]), a, b) == pytest.approx(1.2 - np.hypot(0.8, 0.1))
    assert leg_intrusion(np.array([0.0, 0.0]), a, np.array([0.5, 0.0])) == 0.0  # shorter than the skip


def test_unblocked_legs_takes_the_object_in_the_way_first(planner):
    assert segment_distance(BLOCKED.objects[1], BLOCKED.robot_q[:2], BLOCKED.objects[0]) == pytest.approx(0.1)
    plans = {}
    for order in ("planner", "unblocked_legs"):
        domain = make_domain("pick2d", n_objects=2, plan_order=order)
        sim = domain.make_sim()
        state = domain.reset(sim, BLOCKED)
        plans[order] = plan_task(domain, planner, sim, state)
        validate(domain.task_problem(state), plans[order])
    fd = planner.plan(domain.task_problem(state))
    assert [str(a) for a in plans["planner"]] == [str(a) for a in fd] and str(fd[0]) == "moveto_and_grasp(obj0)"
    assert [str(a) for a in plans["unblocked_legs"]] == ["moveto_and_grasp(obj1)", "transfer(obj1, targ5)", "place_and_retreat(obj1, targ5)",
                                                         "moveto_and_grasp(obj0)", "transfer(obj0, targ3)", "place_and_retreat(obj0, targ3)"]
    # obj0 first pays for the 1.1 m intrusion, ten times over
    cost = {k: straight_leg_cost(p, BLOCKED.robot_q[:2], BLOCKED.objects) for k, p in plans.items()}
    assert cost["planner"] > cost["unblocked_legs"] + 10.0


def test_unblocked_legs_reorders_only_for_a_blocked_leg(planner):
    """With every leg clear, unblocked_legs keeps the planner's obj0 first, though obj1 is nearer; it takes BLOCKED's
    obj1 first."""
    clear = Pick2DProblem(np.array([4.0, -5.0, 0.0]), np.array([[-4.0, -5.0], [5.5, -6.0]]), np.array([3, 5]))
    firsts = {}
    for order in ("planner", "unblocked_legs"):
        domain = make_domain("pick2d", n_objects=2, plan_order=order)
        sim = domain.make_sim()
        firsts[order] = [str(plan_task(domain, planner, sim, domain.reset(sim, p))[0]) for p in (clear, BLOCKED)]
    assert firsts == {"planner": ["moveto_and_grasp(obj0)"] * 2, "unblocked_legs": ["moveto_and_grasp(obj0)", "moveto_and_grasp(obj1)"]}


def test_straight_leg_cost_by_hand():
    """Ten times each straight leg's intrusion by the other object, where the plan has put it by then: robot → obj0,
    obj0 → targ3, targ3 → obj1 (obj0 now on targ3), obj1 → targ5."""
    plan = [GroundAction("moveto_and_grasp", ("obj0",)), GroundAction("transfer", ("obj0", "targ3")), GroundAction("place_and_retreat", ("obj0", "targ3")),
            GroundAction("moveto_and_grasp", ("obj1",)), GroundAction("transfer", ("obj1", "targ5")), GroundAction("place_and_retreat", ("obj1", "targ5"))]
    robot, objects = BLOCKED.robot_q[:2], BLOCKED.objects
    legs = [(robot, objects[0], objects[1]), (objects[0], TARGETS[3], objects[1]), (TARGETS[3], objects[1], TARGETS[3]),
            (objects[1], TARGETS[5], TARGETS[3])]
    by_hand = sum(10.0 * leg_intrusion(other, a, b) for a, b, other in legs)
    assert by_hand > 10.0 and straight_leg_cost(plan, robot, objects) == pytest.approx(by_hand)


def test_unblocked_legs_never_returns_an_order_the_symbolic_domain_rejects(planner):
    """obj1 lies beside targ4, obj0's goal (covers: occupied), and obj0 lies on the robot's straight way to obj1:
    taking obj0 first has the clearer legs, but its transfer cannot start while targ4 is occupied. The plan moves
    obj1 first."""
    domain = make_domain("pick2d", n_objects=2, plan_order="unblocked_legs")
    sim = domain.make_sim()
    problem = Pick2DProblem(np.array([1.0, -6.0, np.pi / 2]), np.array([[1.0, -2.0], TARGETS[4] + [0.36, 0.0]]), np.array([4, 7]))
    state = domain.reset(sim, problem)
    task = domain.task_problem(state)
    plan = plan_task(domain, planner, sim, state)
    validate(task, plan)
    assert str(plan[0]) == "moveto_and_grasp(obj1)"
    obj0_first = [GroundAction("moveto_and_grasp", ("obj0",)), GroundAction("transfer", ("obj0", "targ4")), GroundAction("place_and_retreat",
                                                                                                                         ("obj0", "targ4")),
                  GroundAction("moveto_and_grasp", ("obj1",)), GroundAction("transfer", ("obj1", "targ7")), GroundAction("place_and_retreat",
                                                                                                                         ("obj1", "targ7"))]
    with pytest.raises(InvalidPlan, match="occupied"):
        validate(task, obj0_first)
    assert straight_leg_cost(obj0_first, state.robot[:2], state.objects) < straight_leg_cost(plan, state.robot[:2], state.objects)


def test_planner_labels_relabel_in_the_domains_order(planner):
    """A step whose action cannot start (transfer with the hand empty) is labelled with the first action of the
    planner's plan from its state: grasp(obj1) at BLOCKED's configuration under unblocked_legs, grasp(obj0) otherwise."""
    from tamp_ocp.workers import PlannerLabeller

    transfer0 = (1, 0, 3)
    for order, first in (("planner", (0, 0, 0)), ("unblocked_legs", (0, 1, 0))):
        domain = make_domain("pick2d", n_objects=2, plan_order=order)
        env = DomainEnv(domain, problems=[BLOCKED])
        td = env.reset()
        labeller = PlannerLabeller(domain, planner, env.atoms, PolicySpec(**domain.policy_spec()).heads)
        labels = labeller.label_episode([transfer0] * 3, td["symbolic"].expand(3, -1), td["goal_atoms"], td["configuration"].expand(3, -1))
        assert labels == [first] * 3


def test_unknown_plan_order_names_the_choices():
    for order in ("shortest", "clear_legs", "unblocked_object_legs"):  # the last two were removed
        with pytest.raises(ConfigError, match="valid: planner, unblocked_legs"):
            make_domain("pick2d", n_objects=2, plan_order=order)

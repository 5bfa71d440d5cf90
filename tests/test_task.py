"""Symbolic layer: Fast Downward plans checked by the validator, unsolvable goals, PDDL export, replanning facts."""

import pytest

from tamp_ocp.domains.pick2d.symbolic import make_domain, task_problem
from tamp_ocp.errors import ConfigError, InvalidPlan, PlanningFailed
from tamp_ocp.task import Atom, FastDownwardPlanner, GroundAction, apply, ground_actions, to_pddl, validate

DOMAIN = make_domain()


def one_object_problem(init=(Atom("handempty"),), goal=(2,)):
    import numpy as np

    return task_problem(DOMAIN, frozenset(init), np.array(goal), n_targets=8)


def test_fast_downward_plan_is_valid_and_reaches_the_goal():
    problem = one_object_problem()
    plan = FastDownwardPlanner(timeout_s=20).plan(problem)
    assert [a.name for a in plan] == ["moveto_and_grasp", "transfer", "place_and_retreat"]
    assert plan[1].args == ("obj0", "targ2")
    states = validate(problem, plan)  # independent re-check
    assert Atom("at", ("obj0", "targ2")) in states[-1] and Atom("handempty") in states[-1]


def test_a_repeated_problem_is_answered_from_the_cache_without_fast_downward(monkeypatch):
    import dataclasses

    import unified_planning.shortcuts

    planner = FastDownwardPlanner(timeout_s=20)
    first = planner.plan(one_object_problem(goal=(2,)))
    first.pop()  # the caller's list: the cache keeps its own
    other = planner.plan(one_object_problem(goal=(5,)))
    assert other[1].args == ("obj0", "targ5")

    def no_fast_downward(*args, **kwargs):
        raise AssertionError("Fast Downward was called for a cached problem")

    monkeypatch.setattr(unified_planning.shortcuts, "OneshotPlanner", no_fast_downward)
    renamed = dataclasses.replace(one_object_problem(goal=(2,)), name="another_name")
    again = planner.plan(renamed)  # the name does not change the plan: the same entry
    assert [a.name for a in again] == ["moveto_and_grasp", "transfer", "place_and_retreat"] and again[1].args == ("obj0", "targ2")
    assert (planner.calls, planner.cache_hits) == (3, 1)
    with pytest.raises(AssertionError, match="cached problem"):  # without a cache the same problem goes to Fast Downward
        FastDownwardPlanner(timeout_s=20, cache_size=0).plan(renamed)


def test_validator_rejects_a_plan_with_a_missing_precondition():
    problem = one_object_problem()
    with pytest.raises(InvalidPlan) as err:
        validate(problem, [GroundAction("transfer", ("obj0", "targ2"))])
    assert err.value.step == 0 and "(holding obj0)" in err.value.missing
    with pytest.raises(InvalidPlan, match="goal"):
        validate(problem, [GroundAction("moveto_and_grasp", ("obj0",))])


def test_unreachable_goal_raises_planning_failed():
    # blocked with nothing to unblock it: no action can ever grasp obj0
    problem = one_object_problem(init=(Atom("handempty"), Atom("blocked", ("obj0",))))
    with pytest.raises(PlanningFailed) as err:
        FastDownwardPlanner(timeout_s=20).plan(problem)
    assert err.value.status == "unsolvable" and err.value.pddl is not None


def test_failure_fact_makes_the_planner_clear_the_obstruction_first():
    import numpy as np

    init = frozenset({Atom("handempty"), Atom("obstructs", ("obj1", "obj0")), Atom("blocked", ("obj0",))})
    problem = task_problem(DOMAIN, init, np.array([2, 5]), n_targets=8)
    plan = FastDownwardPlanner(timeout_s=20).plan(problem)
    validate(problem, plan)
    grasps = [a.args[0] for a in plan if a.name == "moveto_and_grasp"]
    assert grasps.index("obj1") < grasps.index("obj0")


def test_conditional_effects_clear_target_and_obstruction():
    import numpy as np

    init = frozenset({Atom("handempty"), Atom("at", ("obj0", "targ1")), Atom("occupied", ("targ1",)),
                      Atom("obstructs", ("obj0", "obj1")), Atom("blocked", ("obj1",))})
    problem = task_problem(DOMAIN, init, np.array([2, 5]), n_targets=8)
    after = apply(problem, GroundAction("moveto_and_grasp", ("obj0",)), init)
    assert Atom("holding", ("obj0",)) in after and Atom("handempty") not in after
    for gone in (Atom("at", ("obj0", "targ1")), Atom("occupied", ("targ1",)), Atom("obstructs", ("obj0", "obj1")), Atom("blocked", ("obj1",))):
        assert gone not in after


def test_pddl_export_round_trips_through_unified_planning():
    from unified_planning.io import PDDLReader

    domain_text, problem_text = to_pddl(one_object_problem())
    assert "(:action transfer" in domain_text and "(at obj0 targ2)" in problem_text
    up_problem = PDDLReader().parse_problem_string(domain_text, problem_text)
    assert {a.name for a in up_problem.actions} == set(DOMAIN.actions)
    assert len(ground_actions(one_object_problem())) == 1 + 8 + 8


def test_bad_arguments_name_the_choices():
    with pytest.raises(ConfigError, match="lama-first"):
        FastDownwardPlanner(search="bfs")
    with pytest.raises(ConfigError, match="transfer"):
        DOMAIN.action("teleport")


def test_action_elimination_drops_a_detour_and_keeps_what_the_goal_needs():
    from tamp_ocp.task import eliminate_redundant_actions

    problem = one_object_problem()
    grasp, place = GroundAction("moveto_and_grasp", ("obj0",)), GroundAction("place_and_retreat", ("obj0", "targ2"))
    detour = [grasp, GroundAction("transfer", ("obj0", "targ5")), GroundAction("transfer", ("obj0", "targ2")), place]
    validate(problem, detour)
    shortened = eliminate_redundant_actions(problem, detour)
    assert shortened == [grasp, GroundAction("transfer", ("obj0", "targ2")), place]
    assert eliminate_redundant_actions(problem, shortened) == shortened  # nothing left to drop


def test_shortened_satisficing_plans_are_as_short_as_the_optimal_search():
    # lama-first detours on this 2-object problem (7 actions); A* with h^max finds the optimum independently
    from tamp_ocp.domains import make_domain

    domain = make_domain("pick2d", n_objects=2)
    sim = domain.make_sim()
    problem = domain.task_problem(domain.reset(sim, domain.sample_problem(1)))
    raw = FastDownwardPlanner(timeout_s=20, shorten=False).plan(problem)
    shortened = FastDownwardPlanner(timeout_s=20).plan(problem)
    optimal = FastDownwardPlanner(search="astar-hmax", timeout_s=20).plan(problem)
    validate(problem, shortened)
    assert len(shortened) == len(optimal) <= len(raw)
    it = iter(raw)
    assert all(a in it for a in shortened)  # a subsequence of the planner's plan


def test_lmcut_on_conditional_effects_names_the_searches_that_work():
    with pytest.raises(PlanningFailed, match="astar-hmax") as err:
        FastDownwardPlanner(search="astar-lmcut", timeout_s=20).plan(one_object_problem())
    assert err.value.status == "unsupported_problem"

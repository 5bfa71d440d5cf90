"""End-to-end TAMP on a 1-object pick2d problem with horizons ≤ 10, judged on the dm_control state."""

import json

import numpy as np
import pytest

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import Pick2DProblem
from tamp_ocp.tamp import TampExpert, write_run
from tamp_ocp.task import FastDownwardPlanner, validate

HORIZONS = {"moveto_and_grasp": 10, "transfer": 10, "place_and_retreat": 7}


@pytest.fixture(scope="module")
def domain():
    return make_domain("pick2d", n_objects=1, horizons=HORIZONS)


def near_problem() -> Pick2DProblem:
    # robot below the object, object 1.8 m below target 4 at (1, 2): every action fits in ≤ 10 knots
    return Pick2DProblem(np.array([1.0, -2.2, np.pi / 2]), np.array([[1.0, 0.2]]), np.array([4]), seed=None)


def test_tamp_solves_executes_and_succeeds_in_mujoco(domain, tmp_path):
    sim = domain.make_sim()
    expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20))
    result = expert.solve(sim, near_problem())
    assert result.status == "success", result.message
    assert [a.horizon <= 10 for a in result.actions] == [True] * 3
    state = sim.state()
    # independent of the planner: the object sits within its radius of target 4 in MuJoCo
    assert np.linalg.norm(state.objects[0] - sim.layout.targets[4]) <= sim.layout.object_radius
    validate(domain.task_problem(domain.reset(domain.make_sim(), near_problem())), [_parse(a) for a in result.plan])
    obs, us, labels = result.samples()
    assert len(obs) == len(us) == len(labels) == sum(a.horizon for a in result.actions)
    assert obs.shape[1] == domain.observation_size and us.shape[1] == 4
    # the policies execute pick2d's binary controls as their sign: the planner only ever commands them at ±1
    binary = list(domain.policy_spec()["binary_controls"])
    assert binary == [3] and np.allclose(np.abs(us[:, binary]), 1.0, atol=1e-3) and len(np.unique(np.sign(us[:, 3]))) == 2
    summary = write_run(tmp_path, result, domain, near_problem())
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["success"] and saved == json.loads(json.dumps(summary))
    for key in ("plan", "time_to_first_action_s", "total_time_s", "final_object_positions", "target_positions", "object_radius"):
        assert key in saved
    assert np.load(tmp_path / "trajectory.npz")["configurations"].shape[1] == 4


def test_failed_refinements_replan_then_give_up_with_a_status(domain):
    # the object lies beyond the top wall, outside the robot's workspace: every grasp OCP is infeasible
    problem = Pick2DProblem(np.array([1.0, 1.0, np.pi / 2]), np.array([[1.0, 4.6]]), np.array([4]))
    expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20), max_replans=2, max_init_retries=0)
    result = expert.solve(domain.make_sim(), problem)
    assert not result.success and result.status == "gave_up" and result.replans == 2
    assert all(a.status == "infeasible" for a in result.actions) and len(result.actions) == 3
    assert "gave up" in result.message


def test_a_refinement_whose_initializer_guess_fails_is_solved_from_the_cold_guess(domain):
    """An initializer whose guess the SQP cannot solve from (the transfer's knots 400 rad and m off, clipped to the
    joint bounds) no longer fails the action: it is solved from the cold guess, executed and marked."""
    from tamp_ocp.errors import OcpInfeasible
    from tamp_ocp.ocp import SqpOptions, solve

    options = SqpOptions(max_iterations=5)

    def far(action, state, prob, cold):
        guess = cold.copy()
        guess[1:, :3] += 400.0
        return guess

    sim = domain.make_sim()
    state = domain.reset(sim, near_problem())
    plan = FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state))
    cold_expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20), solver_options=options, max_init_retries=0)
    ok, state, _, _ = cold_expert.refine_plan(sim, state, plan[:1], [], [])
    assert ok
    prob, cold = domain.build_ocp(plan[1], state)
    with pytest.raises(OcpInfeasible):  # the guess alone fails
        solve(prob, init=far(plan[1], state, prob, cold), options=options)
    records = []
    expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20), solver_options=options, max_init_retries=0, initializer=far)
    ok, state, failed, _ = expert.refine_plan(sim, state, plan[1:2], records, [])
    assert ok and failed is None and records[0].status == "executed" and records[0].cold_fallback


def _parse(text: str):
    from tamp_ocp.task import GroundAction

    name, args = text.rstrip(")").split("(")
    return GroundAction(name, tuple(a.strip() for a in args.split(",") if a.strip()))

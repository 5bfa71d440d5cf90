"""OCP builders: every term vs its numeric twin, solutions checked by independent kinematics and coal distances."""

import logging
from collections import OrderedDict

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
import pytest

from tamp_ocp.errors import ConfigError, OcpInfeasible
from tamp_ocp.ocp import LogIterates, RecordIterates, TrajectoryProblem, constraints, costs, solve
from tamp_ocp.robot import Scene, build_planar_gripper_robot, pair_distance

ROBOT = build_planar_gripper_robot()


def scene_with_post(xy=(0.0, 0.0)) -> Scene:
    scene = Scene()
    scene.add("post", coal.Cylinder(0.3, 2.0), pin.SE3(np.eye(3), np.array([xy[0], xy[1], 0.0])))
    return scene


def random_Q(prob, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(ROBOT.lower * 0.3, ROBOT.upper * 0.3, size=(prob.n_knots, prob.nq)) + np.array([0, 0, 0, 0.35])


def all_terms():
    ref = random_Q(TrajectoryProblem(ROBOT, 6, 0.1), seed=5)
    Rt = pin.exp3(np.array([0.0, 0.0, 0.7]))
    held = pin.SE3(np.eye(3), np.array([0.05, -0.02, 0.0]))
    cost_terms = {"velocity": costs.VelocityNorm(weights=[1, 2, 0.3, 0.1]), "deviation": costs.PolicyDeviation(ref, weights=[1, 1, 0.5, 0.1]),
                  "posture": costs.StateRegularization(np.zeros(4), knots=[0, -1])}
    con_terms = {"start": constraints.StartState(np.array([0.1, 0.2, 0.3, 0.4])),
                 "bounds": constraints.JointBounds(0.2, 0.4, dofs=[3], knots=[1, 2]),
                 "velocity": constraints.VelocityLimits(ROBOT.velocity_limit, intervals=[0, -1]),
                 "position": constraints.FramePosition("grip_site", np.array([1.0, 2.0, 0.0]), knots=[2, -1], axes=(0, 1), offset=np.array([0.1, 0.0, 0.0])),
                 "orientation": constraints.FrameOrientation("grip_site", Rt, knots=[-1]),
                 "holding": constraints.Holding("grip_site", held, np.array([1.0, -1.0, 0.0]), knots=[3], axes=(0, 1))}
    return cost_terms, con_terms


def test_every_cost_matches_its_numeric_twin():
    prob = TrajectoryProblem(ROBOT, 6, 0.1)
    for name, term in all_terms()[0].items():
        f = ca.Function("cost_of_term", [prob.z], [term.expression(prob)])
        for seed in range(3):
            Q = random_Q(prob, seed)
            assert float(f(prob.flatten(Q))) == pytest.approx(term.value(prob, Q), rel=1e-10, abs=1e-12), name


def test_every_constraint_matches_its_numeric_twin():
    prob = TrajectoryProblem(ROBOT, 6, 0.1)
    for name, term in all_terms()[1].items():
        r, lb, ub = term.residual(prob)
        f = ca.Function("residual_of_term", [prob.z], [r])
        for seed in range(3):
            Q = random_Q(prob, seed)
            assert np.allclose(np.array(f(prob.flatten(Q))).ravel(), term.value(prob, Q), atol=1e-10), name
        assert len(np.atleast_1d(lb)) == r.shape[0] and np.all(np.asarray(lb) <= np.asarray(ub))


def test_orientation_residual_is_zero_at_target_and_the_rotation_error_for_small_errors():
    prob = TrajectoryProblem(ROBOT, 2, 0.1)
    term = constraints.FrameOrientation("grip_site", pin.exp3(np.array([0, 0, 0.5])), knots=[-1], axes=(2,))
    Q = np.zeros((3, 4))
    Q[:, 3] = 0.3
    Q[-1, 2] = 0.5
    assert abs(term.value(prob, Q)[0]) < 1e-12
    Q[-1, 2] = 0.5 + 1e-3
    assert term.value(prob, Q)[0] == pytest.approx(1e-3, rel=1e-5)


@pytest.mark.parametrize("axes", [(0, 1, 2), (0, 1), (2,)])
def test_orientation_constraint_holds_only_at_the_target_not_at_half_turns(axes):
    """The Sawyer's grip site at a configuration q, the target R(q)·Rot(a, θ)ᵀ: the constraint holds at θ = 0 and is
    violated at half-turns θ = π (about z, for the planar robot's yaw), where ½·vee(E − Eᵀ) is zero as well; for the
    tilt only, a half-turn about z (the fingers swapped) holds and one about an axis 7° off z (a 14° tilt) does not."""
    from tamp_ocp.robot.sawyer import build_sawyer_robot

    robot = build_sawyer_robot() if axes != (2,) else ROBOT
    prob = TrajectoryProblem(robot, 1, 0.1)
    Q = np.tile(np.r_[0.1, -0.5, 0.2, 1.2, 0.3, 0.8, 0.4, 0.0] if axes != (2,) else np.array([0.0, 0.0, 0.4, 0.3]), (2, 1))
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, Q[-1])
    R = data.oMf[robot.frame_id("grip_site")].rotation
    tilted = np.array([np.sin(0.12), 0.0, np.cos(0.12)])
    cases = {(0, 1, 2): [(np.zeros(3), True), (np.pi * tilted, False), (np.array([0.0, np.pi, 0.0]), False)],
             (0, 1): [(np.zeros(3), True), (np.array([0.0, 0.0, np.pi]), True), (np.pi * tilted, False)],
             (2,): [(np.zeros(3), True), (np.array([0.0, 0.0, np.pi]), False)]}[axes]
    for w, holds in cases:
        target = R @ pin.exp3(w).T
        E = target.T @ R
        assert np.abs(0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])[list(axes)]).max() < 1e-9  # sin θ · axis
        term = constraints.FrameOrientation("grip_site", target, knots=[-1], axes=axes, tolerance=1e-6)
        _, lb, ub = term.residual(prob)
        r = term.value(prob, Q)
        assert bool(np.all((lb - 1e-9 <= r) & (r <= ub + 1e-9))) == holds, (w, r)


def test_policy_deviation_ignores_a_constant_offset_but_not_a_velocity_change():
    prob = TrajectoryProblem(ROBOT, 8, 0.1)
    ref = random_Q(prob, 1)
    term = costs.PolicyDeviation(ref)
    assert term.value(prob, ref + np.array([0.5, -0.3, 0.2, 0.0])) == pytest.approx(0.0, abs=1e-12)
    bent = ref.copy()
    bent[4, 0] += 0.1
    assert term.value(prob, bent) > 1e-3


def test_collision_linearisation_matches_finite_differences():
    prob = TrajectoryProblem(ROBOT, 3, 0.1)
    term = constraints.Collision(scene_with_post((0.5, 0.0)), d_safe=0.05, activation=10.0)
    Q = np.array([[-1.5, 0.1, 0.2, 0.55], [-1.4, 0.2, 0.3, 0.55], [-1.3, 0.3, 0.4, 0.55], [-1.2, 0.4, 0.5, 0.55]])
    m, G, labels = term.linearize(prob, Q)
    assert len(m) == len(labels) == G.shape[0] > 0
    eps = 1e-4
    for j in range(prob.nz):
        dz = np.zeros(prob.nz)
        dz[j] = eps
        mp, _, lp = term.linearize(prob, prob.unflatten(prob.flatten(Q) + dz))
        mm, _, lm = term.linearize(prob, prob.unflatten(prob.flatten(Q) - dz))
        assert lp == lm == labels
        assert np.allclose((mp - mm) / (2 * eps), G[:, j], atol=1e-4)


def test_collision_memo_returns_what_a_fresh_linearisation_gives():
    """The term keeps its last two linearisations: revisiting a trajectory after others gives the fresh result,
    a moved trajectory is not served from the memo, and the shared arrays cannot be written through."""
    prob = TrajectoryProblem(ROBOT, 3, 0.1)
    scene = scene_with_post((0.5, 0.0))
    term = constraints.Collision(scene, d_safe=0.05, activation=10.0)
    Q1 = np.array([[-1.5, 0.1, 0.2, 0.55], [-1.4, 0.2, 0.3, 0.55], [-1.3, 0.3, 0.4, 0.55], [-1.2, 0.4, 0.5, 0.55]])
    Qs = [Q1, Q1 + [0.3, 0.0, 0.0, 0.0], Q1 + [0.0, -0.2, 0.1, 0.0], Q1, Q1 + [0.3, 0.0, 0.0, 0.0], Q1 + [1e-9, 0.0, 0.0, 0.0]]
    for Q in Qs:
        m, G, labels = term.linearize(prob, Q)
        m_fresh, G_fresh, labels_fresh = constraints.Collision(scene, d_safe=0.05, activation=10.0).linearize(prob, Q)
        assert labels == labels_fresh and np.array_equal(m, m_fresh) and np.array_equal(G, G_fresh)
    with pytest.raises(ValueError):
        m[0] = 0.0
    assert len(term._recent) == 2

def reach_around_post(horizon=10, solver="sqp", callbacks=()):
    scene = scene_with_post((0.0, 0.0))
    q0 = np.array([-2.5, -0.2, 0.0, 0.55])
    goal = np.array([2.5, 0.3, 0.0])
    prob = TrajectoryProblem(ROBOT, horizon, 0.1)
    prob.add_cost("smooth", costs.VelocityNorm(weights=[1, 1, 0.3, 0.1]))
    prob.add_constraint("start", constraints.StartState(q0))
    prob.add_constraint("velocity", constraints.VelocityLimits(ROBOT.velocity_limit))
    prob.add_constraint("goal", constraints.FramePosition("grip_site", goal, axes=(0, 1)))
    prob.add_constraint("clear", constraints.Collision(scene, d_safe=0.1))
    init = np.linspace(q0, np.r_[goal[:2] - [0.75, 0.0], 0.0, 0.55], horizon + 1)  # straight through the post
    return prob, scene, q0, goal, solve(prob, init=init, solver=solver, callbacks=callbacks)


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_solution_checked_by_pinocchio_and_coal(solver):
    prob, scene, q0, goal, sol = reach_around_post(solver=solver)
    assert sol.status == "converged" and sol.violation <= 1e-4
    assert sol.xs.shape == (11, 4) and sol.us.shape == (10, 4)
    assert np.allclose(sol.xs[0], q0, atol=1e-8)
    data = ROBOT.model.createData()
    fid = ROBOT.frame_id("grip_site")
    pin.framesForwardKinematics(ROBOT.model, data, sol.xs[-1])
    assert np.allclose(data.oMf[fid].translation[:2], goal[:2], atol=1e-4)
    assert np.all(np.abs(sol.us) <= ROBOT.velocity_limit + 1e-6)
    gdata = ROBOT.geometry.createData()
    post = scene.obstacles[0]
    for q in list(sol.xs) + [0.5 * (a + b) for a, b in zip(sol.xs[:-1], sol.xs[1:])]:
        pin.updateGeometryPlacements(ROBOT.model, data, ROBOT.geometry, gdata, q)
        for i, g in enumerate(ROBOT.geometry.geometryObjects):
            M = gdata.oMg[i]
            d, *_ = pair_distance(g.geometry, coal.Transform3s(M.rotation, M.translation), post.shape, post.transform)
            assert d >= 0.1 - 1e-3


def test_unreachable_goal_raises_ocp_infeasible_naming_the_terms():
    prob = TrajectoryProblem(ROBOT, 3, 0.1)
    prob.add_cost("smooth", costs.VelocityNorm())
    prob.add_constraint("start", constraints.StartState(np.array([-6.0, -6.0, 0.0, 0.55])))
    prob.add_constraint("velocity", constraints.VelocityLimits(ROBOT.velocity_limit))
    prob.add_constraint("goal", constraints.FramePosition("grip_site", np.array([6.0, 2.0, 0.0]), axes=(0, 1)))
    with pytest.raises(OcpInfeasible) as err:
        solve(prob)
    assert "goal" in err.value.violations and err.value.solution is not None
    assert "goal" in str(err.value)


def test_inconsistent_linear_constraints_are_named():
    prob = TrajectoryProblem(ROBOT, 3, 0.1)
    prob.add_constraint("start", constraints.StartState(np.array([0.0, 0.0, 0.0, 0.55])))
    prob.add_constraint("still", constraints.VelocityLimits(0.0))
    prob.add_constraint("moved", constraints.JointBounds(1.0, 1.0, dofs=[0], knots=[-1]))
    with pytest.raises(OcpInfeasible, match="linear constraints"):
        solve(prob)


def test_the_guess_is_projected_onto_the_linear_constraints_by_a_qp_only_when_it_violates_them(monkeypatch):
    from tamp_ocp.ocp import solvers

    prob, *_ = reach_around_post(horizon=6)
    ev, q0 = solvers._Evaluator(prob), prob.constraints["start"].q0
    calls, call_qp = [], solvers._call_qp
    monkeypatch.setattr(solvers, "_call_qp", lambda *a, **k: calls.append(1) or call_qp(*a, **k))
    slow = np.linspace(q0, q0 + [0.01, 0.01, 0.01, 0.0], prob.n_knots)  # from the start, slowly: within every linear constraint
    z = prob.flatten(slow)
    assert solvers._project_linear(ev, z, "qpoases") is z and not calls
    fast = slow.copy()
    fast[1:, 0] += 5.0  # knot 0 → 1 faster than the velocity limit
    projected = prob.unflatten(solvers._project_linear(ev, prob.flatten(fast), "qpoases"))
    assert calls and np.allclose(projected[0], q0, atol=1e-6)
    assert np.all(np.abs(np.diff(projected, axis=0)) / prob.dt <= ROBOT.velocity_limit + 1e-6)


def test_terms_are_named_and_reweightable():
    prob = TrajectoryProblem(ROBOT, 3, 0.1)
    prob.add_cost("smooth", costs.VelocityNorm())
    with pytest.raises(ConfigError, match="smooth"):
        prob.add_cost("smooth", costs.VelocityNorm())
    Q = random_Q(prob)
    before = prob.cost_values(Q)["smooth"]
    prob.set_weight("smooth", 3.0)
    assert prob.cost_values(Q)["smooth"] == pytest.approx(3 * before)
    assert float(prob.compiled.f(prob.flatten(Q))) == pytest.approx(3 * before)
    with pytest.raises(ConfigError, match="smooth"):
        prob.set_weight("nope", 1.0)
    with pytest.raises(ConfigError):
        solve(prob, solver="newton")


def test_a_qp_qpoases_cannot_solve_returns_nan_after_two_tries_and_no_other_solver(monkeypatch, caplog):
    """The fallback chain is bounded: a hot and a fresh qpOASES attempt, then NaN (the SQP shrinks its trust
    region); no qrqp, whose iterations have no time limit. Each failure is a DEBUG record, not a print."""
    from tamp_ocp.ocp import solvers

    caplog.set_level(logging.DEBUG, logger="tamp_ocp.ocp")
    made = []
    original = solvers._qp
    monkeypatch.setattr(solvers, "_qp", lambda *args, **kw: made.append(args[3]) or original(*args, **kw))
    n = 2  # x0 + x1 ≥ 1 and x0 + x1 ≤ −1: infeasible
    res = solvers._solve_qp(n, 2, n, "qpoases", h=ca.DM.eye(n), g=np.zeros(n), a=np.ones((2, n)),
                            lba=np.array([1.0, -np.inf]), uba=np.array([np.inf, -1.0]), lbx=-np.ones(n), ubx=np.ones(n))
    assert np.all(np.isnan(np.asarray(res["x"], float)))
    assert made == ["qpoases", "qpoases"]
    failures = [r for r in caplog.records if r.name == "tamp_ocp.ocp" and r.getMessage().startswith("qp failed")]
    assert [r.levelno for r in failures] == [logging.DEBUG, logging.DEBUG]


def test_padded_collision_rows_leave_the_solution_unchanged(monkeypatch):
    """Padding rows (0 ≥ −inf, slacks fixed at 0) change the QP's shape, not the trajectory the SQP finds (each
    solve from an empty QP cache: qpOASES hot-starts from whatever QP of that shape came before)."""
    from tamp_ocp.ocp import solvers

    solutions = []
    for block in (1, 8):
        monkeypatch.setattr(solvers, "COLLISION_ROW_BLOCK", block)
        monkeypatch.setattr(solvers, "_QP_CACHE", OrderedDict())
        solutions.append(reach_around_post(solver="sqp")[-1])
    unpadded, padded = solutions
    assert unpadded.status == padded.status == "converged"
    assert np.allclose(unpadded.xs, padded.xs, atol=1e-6) and unpadded.iterations == padded.iterations


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_callbacks_see_every_iterate_and_the_last_accepted_one_is_the_solution(solver):
    """One Iterate per outer iterate, numbered 1, 2, …: for the SQP one per QP (as many as Solution.iterations), for
    IPOPT one per convexified subproblem (their subproblem iterations add up to Solution.iterations). Cost and
    violation are those the numeric twins give at the iterate's z; the last accepted z is the solution."""
    record = RecordIterates()
    prob, *_, sol = reach_around_post(horizon=8, solver=solver, callbacks=[record])
    its = record.iterates
    assert its and [it.iteration for it in its] == list(range(1, len(its) + 1))
    assert all(it.solver == solver and it.z.shape == (prob.nz,) for it in its)
    assert sum(it.subproblem_iterations for it in its) == sol.iterations
    if solver == "sqp":
        assert len(its) == sol.iterations and all(it.subproblem_iterations == 1 for it in its)
        assert not all(it.accepted for it in its)  # rejected steps are reported too, at the unchanged iterate
        assert all(np.array_equal(b.z, a.z) for a, b in zip(its, its[1:]) if not b.accepted)
    else:
        assert all(it.accepted for it in its) and len(its) <= sol.iterations
    for it in its:
        Q = prob.unflatten(it.z)
        assert it.cost == pytest.approx(sum(prob.cost_values(Q).values()), rel=1e-10, abs=1e-12)
        assert it.violation == pytest.approx(max(prob.violations(Q).values()), abs=1e-9)
        assert it.merit >= it.cost - 1e-12 and it.trust_radius > 0 and it.penalty > 0
    last = [it for it in its if it.accepted][-1]
    assert np.allclose(last.z, prob.flatten(sol.xs), rtol=0, atol=1e-12)
    assert np.allclose(last.xs, sol.xs, rtol=0, atol=1e-12) and np.allclose(last.us, sol.us, rtol=0, atol=1e-9)
    assert last.cost == pytest.approx(sol.cost, rel=1e-12) and last.violation <= 1e-4


def test_log_iterates_logs_each_iterate_and_a_solve_prints_nothing(monkeypatch, caplog, capsys):
    """LogIterates gives one DEBUG record per iterate on the 'tamp_ocp.ocp' logger; nothing reaches sys.stdout, not
    even qpOASES's banner (CasADi writes it there) from the solvers made during the solve (empty QP cache)."""
    from tamp_ocp.ocp import solvers

    monkeypatch.setattr(solvers, "_QP_CACHE", OrderedDict())
    caplog.set_level(logging.DEBUG, logger="tamp_ocp.ocp")
    record = RecordIterates()
    *_, sol = reach_around_post(horizon=6, callbacks=[LogIterates(), record])
    assert sol.success and capsys.readouterr().out == ""
    logged = [r for r in caplog.records if r.name == "tamp_ocp.ocp" and " it " in r.getMessage()]
    assert len(logged) == len(record.iterates) == sol.iterations and all(r.levelno == logging.DEBUG for r in logged)
    assert all(f"it {it.iteration} mu " in r.getMessage() for r, it in zip(logged, record.iterates))

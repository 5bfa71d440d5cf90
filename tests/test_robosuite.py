"""robosuite PickPlace with the Sawyer: Pinocchio kinematics vs MuJoCo, each action's OCP solved and
executed with its post-conditions checked on the MuJoCo state, robosuite's own success test, bad input."""

import numpy as np
import pinocchio as pin
import pytest

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite import RobosuiteOcpParams
from tamp_ocp.domains.robosuite.layout import BIN_WALL_TOP
from tamp_ocp.domains.robosuite.observation import observation_slices
from tamp_ocp.domains.robosuite.probes import straight_grasp
from tamp_ocp.domains.robosuite.symbolic import LIFT_CLEARANCE, finger_misalignment, ready
from tamp_ocp.errors import ConfigError
from tamp_ocp.ocp import SqpOptions, solve
from tamp_ocp.robot.sawyer import sawyer_finger_axis
from tamp_ocp.task import Atom, FastDownwardPlanner, validate

# horizons ≤ 10 knots: 5 control steps (0.25 s) per knot and short phases
SMALL = RobosuiteOcpParams(knot_steps=5, descend_knots=3, close_knots=2, lift_knots=3, open_knots=2, retreat_knots=3,
                           hold_knots=1, min_move_knots=4, max_move_knots=9)


@pytest.fixture(scope="module")
def cereal():
    domain = make_domain("robosuite", n_objects=1, ocp=SMALL)
    return domain, domain.make_sim()


def test_pinocchio_grip_site_equals_mujoco(cereal):
    domain, sim = cereal
    robot, data = domain.robot, domain.robot.model.createData()
    mj = sim.env.sim
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(robot.lower[:7], robot.upper[:7])
        mj.data.qpos[sim.arm_q] = q
        mj.forward()
        pin.framesForwardKinematics(robot.model, data, np.r_[q, 0.0])
        M = data.oMf[robot.frame_id("grip_site")]
        worst = max(worst, np.abs(M.translation - mj.data.site_xpos[sim.grip_site]).max(),
                    np.abs(M.rotation - mj.data.site_xmat[sim.grip_site].reshape(3, 3)).max())
    assert worst < 1e-9


def test_an_episode_is_a_function_of_its_problem_and_a_restored_step_repeats_exactly(cereal):
    domain, sim = cereal
    problem, commands = domain.sample_problem(5), np.random.default_rng(0).uniform(-1, 1, (12, 8))
    saved, runs = np.random.get_state(), []
    try:
        for seed in (0, 1):  # robosuite's env.reset() draws its placements from numpy's global generator
            np.random.seed(seed)
            domain.reset(sim, problem)
            for u in commands:
                sim.step(u)
            runs.append(sim.env.sim.data.qpos.copy())
    finally:
        np.random.set_state(saved)
    assert np.array_equal(runs[0], runs[1])  # bit for bit: no trace of the random placement is left
    domain.reset(sim, problem)
    for u in commands[:6]:
        sim.step(u)
    snap = sim.snapshot()
    for u in commands[6:]:
        sim.step(u)
    sim.restore(snap)
    for u in commands[6:]:
        sim.step(u)
    assert np.array_equal(sim.env.sim.data.qpos, runs[0])


def test_every_joint_moves_under_joint_velocity_control(cereal):
    domain, sim = cereal
    problem = domain.sample_problem(0)
    for j in range(7):
        domain.reset(sim, problem)
        q0 = sim.state().robot[:7].copy()
        for _ in range(4):
            sim.step(np.r_[np.eye(7)[j], -1.0])
        moved = sim.state().robot[:7] - q0
        assert moved[j] > 0.05, f"joint {j} moved {moved[j]:.3f} rad"  # 0.2 s at 0.5 rad/s ≈ 0.09


def test_each_action_refined_executed_and_its_post_conditions_hold_in_mujoco(cereal):
    domain, sim = cereal
    problem = domain.sample_problem(3)
    state = domain.reset(sim, problem)
    assert not domain.success(state)
    plan = FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state))
    assert [str(a) for a in plan] == ["moveto(cereal)", "grasp(cereal)", "moveholding(cereal)", "putdown(cereal)"]
    validate(domain.task_problem(state), plan)
    options = SqpOptions(**domain.solver_defaults)
    for action in plan:
        prob, init = domain.build_ocp(action, state)
        assert prob.horizon <= 10
        sol = solve(prob, init=init, options=options)
        # independent check: every constraint by its Pinocchio/numpy twin, collisions by coal
        assert max(prob.violations(sol.xs).values()) <= 1e-3
        obs, us, qs, held = domain.execute(sim, sol.xs, action=action)
        assert us.shape == (prob.horizon * SMALL.knot_steps, 8) and obs.shape[1] == domain.observation_size
        assert np.all(np.abs(us) <= 1.0)
        state = sim.state()
        assert domain.failed_post(action, state) == [], action
        if action.name == "grasp":  # done once the fingers have stopped on it and it is lifted: not while the gap still shrinks > 1 mm a step
            sl = observation_slices(1)
            gap = obs[:, sl["finger_gap"]][:, 0]
            closing = np.r_[np.diff(gap) < -0.001, False] & (obs[:, sl["gripper"]][:, 0] > 0)
            assert closing.sum() >= 3 and not held[closing].any() and held[-1]
            stopped = np.flatnonzero(closing)[-1] + 2  # the fingers have stopped on it, the lift has not begun: not lifted yet
            assert not held[stopped] and not held[: stopped + 1].any()
    # robosuite's own test, on the MuJoCo state
    assert sim.env._check_success() and domain.success(state)
    assert state.in_bin.tolist() == [True]


def mujoco_z_range(sim, name: str) -> tuple[float, float]:
    """Lowest and highest world z (m) of object ``name``'s contact mesh, from MuJoCo's vertices and geom pose."""
    m, d = sim.env.sim.model, sim.env.sim.data
    gid = m.geom_name2id(sim.objects[name].contact_geoms[0])
    mesh = m.geom_dataid[gid]
    z = d.geom_xpos[gid][2] + m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]] @ d.geom_xmat[gid].reshape(3, 3)[2]
    return float(z.min()), float(z.max())


def test_grasp_lifts_the_milk_over_the_taller_cereal_and_lifted_waits_for_it():
    """Two objects, the milk grasped first, the cereal box standing 7 cm above the bin walls: the grasp rises until
    the milk's bottom clears the cereal's top in MuJoCo, and grasp's post-conditions (so D_task's relabelling) hold
    only from there, not as soon as the milk has cleared the walls."""
    domain = make_domain("robosuite", n_objects=2, ocp=SMALL)
    sim = domain.make_sim()
    state = domain.reset(sim, domain.sample_problem(100000))
    plan = FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state))
    assert [str(a) for a in plan[:2]] == ["moveto(milk)", "grasp(milk)"]
    for action in plan[:2]:
        prob, init = domain.build_ocp(action, state)
        assert prob.horizon <= 10
        sol = solve(prob, init=init, options=SqpOptions(**domain.solver_defaults))
        heights = []  # (the milk's bottom, the cereal's top) in MuJoCo (m) before each step and after the last

        def measure(_):
            heights.append((mujoco_z_range(sim, "milk")[0], mujoco_z_range(sim, "cereal")[1]))

        _, _, _, held = domain.execute(sim, sol.xs, action=action, on_step=measure)
        state = sim.state()
    assert domain.failed_post(plan[1], state) == []
    bottom, cereal_top = np.array(heights[:-1]).T  # when each observation was taken
    clearance = bottom - cereal_top
    assert clearance[0] < -0.1 and clearance[-1] >= LIFT_CLEARANCE
    assert held[-1] and np.all(clearance[held] >= LIFT_CLEARANCE - 1e-3)
    assert np.any(~held & (bottom > BIN_WALL_TOP + 0.01))  # over the walls, below the cereal's top: not lifted yet


def test_grasp_pose_is_reached_in_mujoco(cereal):
    """After moveto, MuJoCo's grip site is where the OCP put the pregrasp (tracking error, not planning)."""
    domain, sim = cereal
    state = domain.reset(sim, domain.sample_problem(5))
    action = FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state))[0]
    prob, init = domain.build_ocp(action, state)
    sol = solve(prob, init=init, options=SqpOptions(**domain.solver_defaults))
    domain.execute(sim, sol.xs, record=False)
    target = prob.constraints["pregrasp"].target
    assert np.linalg.norm(sim.state().grip_pos - target) < 0.01
    # ready reads the fingers' closing axis as the site's x axis: the model's finger axis, in the site frame
    assert abs(abs(sawyer_finger_axis(domain.robot)[0]) - 1.0) < 1e-9
    assert ready(sim.state(), "cereal") and finger_misalignment(sim.state(), "cereal") < 0.05
    mj = sim.env.sim
    mj.data.qpos[sim.arm_q[6]] += 0.3  # the wrist turned 0.3 rad about the vertical: no longer ready
    mj.forward()
    assert finger_misalignment(sim.state(), "cereal") == pytest.approx(0.3, abs=0.06) and not ready(sim.state(), "cereal")
    # domain.ready_yaw: the symbolic domain's ready takes that tolerance instead (the default's stays)
    atom = Atom("ready", ("cereal",))
    assert atom not in domain.symbolic_state(sim.state())
    assert atom in make_domain("robosuite", n_objects=1, ready_yaw=0.4).symbolic_state(sim.state())
    with pytest.raises(ConfigError, match="domain.ready_yaw"):
        make_domain("robosuite", n_objects=1, ready_yaw=2.0)


def test_a_straight_grasp_holds_the_milk_far_off_its_narrow_side_and_misses_it_off_its_axis():
    """What domain.ready_yaw rests on (docs/notes/learning_robosuite.md#two-objects-where-the-policy-stops): MuJoCo's
    fingers close on the milk carton and lift it with the wrist 0.6 rad off its narrow side, four times the default
    READY_YAW; the same descent 6 cm off the carton's axis (along the fingers' closing axis) holds nothing."""
    domain = make_domain("robosuite", objects=["milk"])
    sim = domain.make_sim()
    problem = domain.sample_problem(1000)
    assert straight_grasp(domain, sim, problem, "milk", yaw=0.6)
    assert not straight_grasp(domain, sim, problem, "milk", offset=(0.06, 0.0))


def test_execution_noise_perturbs_what_runs_and_the_labels_stay_the_clean_feedback_commands(cereal):
    """train.extensions.execution_noise: each recorded control is the tracking law's command at the measured joints
    (recomputed here from the executed configurations), while the joints move off the noiseless execution; the last
    knot interval runs the clean commands (the simulator's own inputs, recorded)."""
    from tamp_ocp.domains.tracking import ExecutionNoise

    domain, sim = cereal
    problem = domain.sample_problem(5)
    state = domain.reset(sim, problem)
    action = FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state))[0]
    prob, init = domain.build_ocp(action, state)
    sol = solve(prob, init=init, options=SqpOptions(**domain.solver_defaults))
    _, _, clean_qs, _ = domain.execute(sim, sol.xs, action=action)
    domain.reset(sim, problem)
    executed, step = [], sim.step
    sim.step = lambda u: (executed.append(np.array(u)), step(u))[1]
    try:
        _, us, qs, _ = domain.execute(sim, sol.xs, action=action, noise=ExecutionNoise(0.3, 8, fixed=(7,), seed=0))
    finally:
        del sim.step
    ks = SMALL.knot_steps
    executed = np.array(executed)
    assert np.array_equal(executed[-ks:], us[-ks:]) and (np.abs(executed[:-ks, :7] - us[:-ks, :7]).max(axis=1) > 0).all()
    for t in range(len(us)):
        k, step = divmod(t, ks)
        target = sol.xs[k, :7] + (step + 1) / ks * (sol.xs[k + 1, :7] - sol.xs[k, :7])
        assert us[t, :7] == pytest.approx(np.clip((target - qs[t, :7]) / sim.dt / sim.velocity_scale, -1, 1), abs=1e-9)
    assert set(np.abs(us[:, 7])) == {1.0}
    assert np.abs(qs[:, :7] - clean_qs[:, :7]).max() > 0.01


def test_bad_objects_give_named_errors_with_the_choices():
    with pytest.raises(ConfigError, match="domain.objects.*cereal"):
        make_domain("robosuite", objects=["cereal", "banana"])
    for n in (0, 5):
        with pytest.raises(ConfigError, match="domain.n_objects"):
            make_domain("robosuite", n_objects=n)
    with pytest.raises(ConfigError, match="domain.n_objects"):
        make_domain("robosuite", n_objects=2, objects=["cereal"])


def test_policy_spec_selects_the_gripper_to_object_and_to_bin_translations():
    domain = make_domain("robosuite", objects=["milk", "can"])
    spec = domain.policy_spec()
    assert spec["heads"] == {"action": 4, "object": 2} and spec["control_dim"] == 8
    assert domain.action_labels("putdown(can)") == {"action": 3, "object": 1}
    assert str(domain.ground_action({"action": 1, "object": 0})) == "grasp(milk)"


def test_the_object_rotation_input_is_continuous_and_sees_the_object_only_up_to_its_symmetries():
    """Gripper pointing down over an upright object: the relative rotation is a half-turn, where axis-angle flips
    under 1 mrad of tilt (the report's input; STACK.md gotcha 11) and the lines do not. A box turned half a turn
    about any of its axes, or a cylinder turned about its axis, gives the same input; a box turned a quarter turn
    does not. The entries are the products of the axes' components in the grip frame (computed here from Pinocchio's
    rotations)."""
    from tamp_ocp.domains.robosuite.observation import object_lines, primitive_axes

    grip_down = pin.rpy.rpyToMatrix(np.pi, 0.0, 0.3)  # z down, fingers turned 0.3 rad
    before, after = pin.rpy.rpyToMatrix(1e-3, 0.0, 0.0), pin.rpy.rpyToMatrix(-1e-3, 0.0, 0.0)  # the object tilted ±1 mrad
    log_jump = np.abs(pin.log3(grip_down.T @ before) - pin.log3(grip_down.T @ after)).max()
    lines_jump = np.abs(object_lines(grip_down, before, "box") - object_lines(grip_down, after, "box")).max()
    assert log_jump > 3.0 and lines_jump < 3e-3
    R = pin.rpy.rpyToMatrix(0.2, -0.4, 1.1)
    half_turns = [pin.exp3(np.pi * e) for e in np.eye(3)]
    for H in half_turns:
        assert np.abs(object_lines(grip_down, R @ H, "box") - object_lines(grip_down, R, "box")).max() < 1e-12
    quarter = pin.exp3(np.array([0.0, 0.0, np.pi / 2]))
    assert np.abs(object_lines(grip_down, R @ quarter, "box") - object_lines(grip_down, R, "box")).max() > 0.1
    for turn in (pin.exp3(np.array([0.0, 0.0, 0.7])), half_turns[0]):
        assert np.abs(object_lines(grip_down, R @ turn, "cylinder") - object_lines(grip_down, R, "cylinder")).max() < 1e-12
    x, z = (grip_down.T @ R)[:, 0], (grip_down.T @ R)[:, 2]
    upper = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    assert np.allclose(object_lines(grip_down, R, "box"), [x[i] * x[j] for i, j in upper] + [z[i] * z[j] for i, j in upper])
    assert np.allclose(object_lines(grip_down, R, "cylinder")[:6], 0.0)
    for kind in ("box", "cylinder"):  # primitive_axes inverts them up to the symmetries
        P = primitive_axes(object_lines(grip_down, R, kind), kind)
        assert np.allclose(P.T @ P, np.eye(3)) and np.isclose(np.linalg.det(P), 1.0)
        assert np.allclose(object_lines(np.eye(3), P, kind), object_lines(grip_down, R, kind))


def test_the_observation_reads_the_state_and_stage_2_does_not_see_the_last_gripper_command(cereal):
    """The observation's slices against the state they come from: the gripper command and finger gap, the object's
    centre and axes relative to the grip site. Stage 2's controls do not change with the last gripper command (its
    label is the next command, which it would copy); the task net's logits do."""
    import torch

    from tamp_ocp.domains.robosuite.observation import observation
    from tamp_ocp.policy import MotionPolicyNet, PolicySpec, TaskPolicyNet

    domain, sim = cereal
    state = domain.reset(sim, domain.sample_problem(3))
    obs, sl = observation(state), observation_slices(1)
    assert obs.shape == (domain.observation_size,) == (7 + 3 + 3 + 12 + 3 + 4,) and obs[sl["gripper"]][0] == state.robot[7]
    assert np.allclose(obs[sl["q"]], state.robot[:7]) and obs[sl["finger_gap"]][0] == pytest.approx(state.fingers[0] - state.fingers[1])
    v = sim.env.sim.data.qvel[sim.finger_v]
    assert obs[sl["finger_gap_rate"]][0] == pytest.approx(v[0] - v[1], abs=1e-7)
    assert np.allclose(obs[sl["grip_to_obj"]], state.object_centre(0) - state.grip_pos, atol=1e-6)
    R = state.grip_rot.T @ state.object_rot(0) @ state.shapes[0].rot_in_body  # the cereal box's axes in the grip frame
    lines = obs[sl["obj_lines"]]
    assert np.allclose([lines[0], lines[3], lines[5]], R[:, 0] ** 2, atol=1e-6) and np.allclose([lines[6], lines[9], lines[11]], R[:, 2] ** 2, atol=1e-6)
    spec = PolicySpec(**domain.policy_spec())
    torch.manual_seed(0)
    motion, task = MotionPolicyNet(spec, separate=True), TaskPolicyNet(spec)
    x = torch.as_tensor(obs).repeat(2, 1)
    x[1, sl["gripper"]] = -x[1, sl["gripper"]]  # the other command
    action, params = torch.tensor([1, 1]), torch.randn(1, 3).repeat(2, 1)
    with torch.no_grad():
        controls, logits = motion(x, action, params), task(x)[0]
    assert torch.allclose(controls[0], controls[1], rtol=0, atol=1e-6) and (logits[0] - logits[1]).abs().max() > 1e-3


def test_the_kinematic_rollout_follows_mujocos_rollout_of_the_same_commands(cereal):
    """40 control steps (2 s) of joint-velocity commands, integrated on the Pinocchio model and stepped in MuJoCo
    through robosuite's controller: the joints agree within 0.02 rad and the grip site within 1 cm (measured: 7 mrad
    and 2.5 mm, over 0.6 rad of motion), the object not held stays put. A held object keeps its placement in the
    grip frame."""
    from tamp_ocp.domains.robosuite.kinematic import KinematicRollout

    domain, sim = cereal
    start = domain.reset(sim, domain.sample_problem(3))
    predict = domain.rollout_predictor(sim, start)
    commands = np.c_[np.sin(np.linspace(0.0, 3.0, 40))[:, None] * np.random.default_rng(0).uniform(-1, 1, 7), -np.ones(40)]
    modelled = start
    for u in commands:
        modelled = predict(modelled, u)
        sim.step(u)
    simulated = domain.read_state(sim)
    assert np.abs(simulated.robot[:7] - start.robot[:7]).max() > 0.3  # the arm did move
    assert np.abs(modelled.robot[:7] - simulated.robot[:7]).max() < 0.02
    assert np.linalg.norm(modelled.grip_pos - simulated.grip_pos) < 0.01 and np.abs(modelled.grip_rot - simulated.grip_rot).max() < 0.02
    assert np.allclose(modelled.objects, start.objects) and np.abs(simulated.objects - start.objects).max() < 0.01
    carried = KinematicRollout(domain.robot, start, 0, sim.dt, sim.velocity_scale)
    closed = commands * np.r_[np.ones(7), -1.0]  # the gripper kept shut: opened, it lets go (the next test)
    moved = carried.step(carried.step(start, closed[10]), closed[20])
    relative = [pin.SE3(s.grip_rot, s.grip_pos).actInv(pin.SE3(s.object_rot(0), s.objects[0, :3])) for s in (start, moved)]
    assert np.linalg.norm(moved.grip_pos - start.grip_pos) > 1e-3 and np.allclose(relative[0].homogeneous, relative[1].homogeneous, atol=1e-9)
    assert make_domain("robosuite", policy_rollout="simulator").rollout_predictor(sim, start) is None


def test_the_kinematic_rollouts_fingers_close_on_the_object_carry_it_and_let_it_go_as_mujocos_do(cereal):
    """The commands MuJoCo executed for grasp and putdown, replayed on the Pinocchio model: the finger gap follows
    MuJoCo's within 1 cm (measured: 6 mm while they close), stops where MuJoCo's stopped on the cereal within 2 mm, the object rides
    up with the lift to within 1 cm, and stays where it was let go after the fingers open."""
    from tamp_ocp.domains.robosuite.kinematic import FINGER_SPEED

    domain, sim = cereal
    state = domain.reset(sim, domain.sample_problem(3))
    options = SqpOptions(**domain.solver_defaults)
    sl = observation_slices(1)
    for action in FastDownwardPlanner(timeout_s=20).plan(domain.task_problem(state)):
        prob, init = domain.build_ocp(action, state)
        start = domain.read_state(sim)
        predict = domain.rollout_predictor(sim, start)
        obs, us, _, _ = domain.execute(sim, solve(prob, init=init, options=options).xs, action=action)
        modelled = [start]
        for u in us:
            modelled.append(predict(modelled[-1], u))
        mujoco_gap = np.r_[obs[1:, sl["finger_gap"]][:, 0], domain.read_state(sim).finger_gap]
        model_gap = np.array([m.finger_gap for m in modelled[1:]])
        end = domain.read_state(sim)
        if action.name == "grasp":
            assert np.abs(model_gap - mujoco_gap).max() < 0.01
            assert abs(model_gap[-1] - end.finger_gap) < 0.002 and model_gap[0] - model_gap[-1] > 0.03  # it closed, on the box
            assert end.objects[0, 2] - start.objects[0, 2] > 0.05  # lifted in MuJoCo…
            assert np.linalg.norm(modelled[-1].objects[0, :3] - end.objects[0, :3]) < 0.01  # …and in the model
            assert max(abs(m.finger_gap_rate) for m in modelled) <= FINGER_SPEED + 1e-9
        if action.name == "putdown":
            assert np.abs(model_gap - mujoco_gap).max() < 0.01 and model_gap[-1] > 0.015  # open
            assert np.linalg.norm(modelled[-1].objects[0, :3] - end.objects[0, :3]) < 0.02  # let go where MuJoCo set it down
            assert modelled[-1].grip_pos[2] - modelled[-1].objects[0, 2] > 0.05  # the hand retreated without it
        state = end


def test_env_specs_and_a_visited_state_as_a_problem(cereal):
    from torchrl.envs.utils import check_env_specs

    from tamp_ocp.envs import DomainEnv
    from tamp_ocp.task import Atom

    domain, _ = cereal
    env = DomainEnv(domain, max_steps=4, seed=0)
    check_env_specs(env)
    td = env.rollout(6)
    assert td.shape[0] == 4 and td[-1]["next", "truncated"].item()
    assert td["action"].shape == (4, 8) and td["goal"][0].tolist() == [2]  # cereal's bin is robosuite's object id 2
    sym = dict(zip(env.atoms, td[0]["symbolic"].tolist()))
    assert sym[Atom("handempty", ())] and not sym[Atom("inbin", ("cereal",))]
    # the last visited state, rebuilt from its configuration, is the same MuJoCo state
    configuration = td[-1]["next", "configuration"].numpy()
    problem = domain.problem_from_configuration(configuration, td[-1]["next", "goal"].numpy())
    sim = domain.make_sim()
    state = domain.reset(sim, problem)
    assert np.array_equal(sim.full_state(), configuration) and np.allclose(state.robot, env.state.robot)
    # MuJoCo's body poses after a step lag qpos by one physics substep; after the reset they are exact
    assert np.allclose(state.objects, env.state.objects, atol=1e-3)


def test_one_inline_training_step_writes_the_datasets(cereal, tmp_path):
    from tamp_ocp.config import load_config
    from tamp_ocp.runtime import InlineRuntime
    from tamp_ocp.tamp import TampExpert

    domain, _ = cereal
    expert = TampExpert(domain, FastDownwardPlanner(timeout_s=20), solver_options=SqpOptions(**domain.solver_defaults))
    cfg = load_config(["domain=robosuite", "feedback=full", "train.steps_per_iteration=2", "train.batch_size=8", "train.p_new=1.0",
                       "rollouts.max_steps=10", "runtime.rollout_every=1", "policy.separate_motion_nets=true"])
    rt = InlineRuntime(domain, expert, tmp_path, cfg)
    metrics = rt.run(max_iterations=1, progress=False)
    assert metrics["plans_done"] == 1 and metrics["D_motion"] > 0 and metrics["D_task"] > 0 and metrics["D_neg"] > 0
    assert all(t.steps == 2 for t in rt.trainers.values())
    assert (tmp_path / "checkpoint.pt").exists()


def test_inverse_kinematics_reaches_a_pose_of_another_configuration():
    from tamp_ocp.domains.robosuite.layout import SAWYER_INIT_QPOS
    from tamp_ocp.robot import build_sawyer_robot, inverse_kinematics

    robot = build_sawyer_robot()
    data = robot.create_data()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q_goal = np.r_[SAWYER_INIT_QPOS + rng.uniform(-0.6, 0.6, 7), 0.0]
        pin.framesForwardKinematics(robot.model, data.data, q_goal)
        target = data.data.oMf[robot.frame_id("grip_site")].copy()
        q, err = inverse_kinematics(robot, data, "grip_site", target, np.r_[SAWYER_INIT_QPOS, 0.0], dofs=list(range(7)))
        pin.framesForwardKinematics(robot.model, data.data, q)
        reached = data.data.oMf[robot.frame_id("grip_site")]
        assert np.linalg.norm(reached.translation - target.translation) < 1e-3 and err < 1e-3
        assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 1e-3


def test_the_scripted_labeller_finds_a_knocked_box_on_robosuite_from_recorded_states(cereal):
    """held_objects and object_travel read recorded configurations back in MuJoCo: a cereal box that slides 5 cm a
    step from row 21 on, unheld, is the mistake the scripted labeller marks, at the step a hand computation gives."""
    from tamp_ocp.workers.labels import ScriptedLabeller

    domain, sim = cereal
    state = domain.reset(sim, domain.sample_problem(3))
    c = np.repeat(domain.configuration(sim, state)[None], 31, axis=0)
    addr = sim.env.sim.model.get_joint_qpos_addr(sim.objects["cereal"].joints[0])[0]  # the box's free joint: x first
    c[20:, addr] += 0.05 * np.arange(11)
    assert not domain.held_objects(c).any()
    travel = domain.object_travel(c)[:, 0]
    assert np.allclose(travel[:20], 0.0, atol=1e-9) and np.allclose(travel[20:], 0.05, atol=1e-9)
    labeller = ScriptedLabeller(domain, threshold=0.12)
    assert labeller.first_mistake(c) == 23  # 0.15 m by row 23: the first sum past 0.12 m
    assert labeller.keys(c) == ["right", "right", "space"]  # the segment of steps 12-23 holds it
    assert ScriptedLabeller(domain, threshold=0.12).first_mistake(c[:20]) is None

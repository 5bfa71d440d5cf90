"""pick2d in dm_control: scene, LIDAR against geometry, control, grasp physics, predicates, sampler, errors."""

import numpy as np
import pytest

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import Pick2DProblem, Pick2DSim, Pick2DState, observation, observation_slices, sample_problem
from tamp_ocp.domains.pick2d.symbolic import at, covers, handempty, holding, occupied, over, retreated
from tamp_ocp.errors import ConfigError
from tamp_ocp.robot.kinematics import forward_kinematics, frame_placement


@pytest.fixture(scope="module")
def sim1():
    return Pick2DSim(1)


def test_scene_has_robot_objects_targets_and_walls():
    sim = Pick2DSim(3)
    m = sim.physics.model
    names = {m.id2name(i, "geom") for i in range(m.ngeom)}
    assert {"obj0", "obj1", "obj2", "robot_body", "wall_left", "wall_top"} <= names
    assert m.nsite == 8 and m.nu == 5
    state = sim.reset(np.array([0.0, -3.0, 0.3]), np.array([[1.0, -5.0], [3.0, -5.0], [5.0, -6.0]]), np.array([0, 4, 7]))
    assert np.allclose(state.objects, [[1.0, -5.0], [3.0, -5.0], [5.0, -6.0]])
    assert np.allclose(state.robot[:3], [0.0, -3.0, 0.3]) and state.robot[3] == pytest.approx(0.55)


def test_lidar_matches_the_geometry(sim1):
    sim1.reset(np.array([0.0, 0.0, 0.0]), np.array([[3.0, 0.0]]), np.array([0]))
    rays = sim1.lidar()
    assert rays.shape == (39,)
    assert rays[0] == pytest.approx(3.0 - 0.3, abs=1e-6)  # ray 0 along the heading hits the object's side
    angles = sim1.lidar_angles
    up = int(np.argmin(np.abs(angles - np.pi / 2)))
    # top wall inner face at y = 3.5: a ray at angle a reaches it after 3.5 / sin(a)
    assert rays[up] == pytest.approx(3.5 / np.sin(angles[up]), abs=1e-6)
    sim1.reset(np.array([0.0, 0.0, np.pi]), np.array([[3.0, 0.0]]), np.array([0]))
    assert sim1.lidar()[0] == pytest.approx(8.5, abs=1e-6)  # now facing the left wall at x = -8.5


def test_velocity_control_moves_the_robot(sim1):
    sim1.reset(np.array([0.0, -3.0, 0.0]), np.array([[5.0, -7.0]]), np.array([0]))
    for _ in range(10):
        sim1.step(np.array([1.0, -0.5, 0.2, -1.0]))
    q = sim1.state().robot
    assert q[0] == pytest.approx(1.0, abs=0.05) and q[1] == pytest.approx(-3.5, abs=0.05) and q[2] == pytest.approx(0.2, abs=0.02)


def test_closed_gripper_carries_the_object_and_predicates_follow(sim1):
    # object exactly at the grip site (0.75 ahead of the robot): close, then drive
    state = sim1.reset(np.array([0.0, -5.0, 0.0]), np.array([[0.75, -5.0]]), np.array([3]))
    assert handempty(state) and not holding(state, "obj0")
    for _ in range(4):
        sim1.step(np.array([0.0, 0.0, 0.0, 1.0]))
    state = sim1.state()
    assert holding(state, "obj0") and not handempty(state)
    for _ in range(10):
        sim1.step(np.array([0.0, 2.0, 0.5, 1.0]))
    state = sim1.state()
    assert holding(state, "obj0")
    grip = state.robot[:2] + 0.75 * np.array([np.cos(state.robot[2]), np.sin(state.robot[2])])
    assert np.linalg.norm(state.objects[0] - grip) < 0.1  # MuJoCo agrees with the planner's rigid-grasp model


def test_at_over_occupied_on_states(sim1):
    t = sim1.layout.targets[3]
    state = sim1.reset(np.array([t[0], t[1] - 3.0, np.pi / 2]), np.array([t + [0.1, 0.0]]), np.array([3]))
    assert at(state, "obj0", "targ3") and occupied(state, "targ3") and not occupied(state, "targ4")
    assert not over(state, "obj0", "targ3")  # not held
    state = sim1.reset(np.array([t[0], t[1] - 3.0, np.pi / 2]), np.array([t + [0.5, 0.0]]), np.array([3]))
    assert not at(state, "obj0", "targ3")
    # retreated: facing the object from below, the finger tips (1.15 m ahead of the robot) clear of it by 0.1 m
    for behind, clear in ((0.75, False), (1.15 + 0.3 + 0.05, False), (1.15 + 0.3 + 0.15, True), (0.75 + 1.0, True)):
        state = sim1.reset(np.array([t[0], t[1] - behind, np.pi / 2]), np.array([t]), np.array([3]))
        assert retreated(state, "obj0") == clear, behind


def test_an_object_released_beside_its_target_can_be_planned_again():
    """obj0 lies 1.2 radii beside its goal target: not at it, but covering it (so targ3 is occupied). Grasping obj0
    frees targ3 (covers), so Fast Downward finds grasp, transfer and place back; before covers, targ3 stayed
    occupied after the grasp and the problem was unsolvable."""
    from tamp_ocp.task import make_planner, validate

    domain = make_domain("pick2d", n_objects=1)
    sim = domain.make_sim()
    t = sim.layout.targets[3]
    state = domain.reset(sim, Pick2DProblem(np.array([t[0], t[1] - 3.0, np.pi / 2]), np.array([t + [1.2 * sim.layout.object_radius, 0.0]]), np.array([3])))
    assert not at(state, "obj0", "targ3") and covers(state, "obj0", "targ3") and occupied(state, "targ3")
    problem = domain.task_problem(state)
    plan = make_planner("fast_downward").plan(problem)
    validate(problem, plan)
    assert [str(a) for a in plan] == ["moveto_and_grasp(obj0)", "transfer(obj0, targ3)", "place_and_retreat(obj0, targ3)"]


def test_sampler_spacing_targets_and_bad_counts():
    for n in (1, 5):
        p = sample_problem(n, 7)
        pts = np.vstack([p.robot_q[:2], p.objects])
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + 1e9 * np.eye(n + 1)
        assert d.min() >= 2.0 and len(set(p.goal)) == n and np.all((p.objects[:, 1] >= -8) & (p.objects[:, 1] < -2))
    for bad in (0, 6):
        with pytest.raises(ConfigError, match="1, 2, 3, 4, 5"):
            make_domain("pick2d", n_objects=bad)
    with pytest.raises(ConfigError, match="pick2d"):
        make_domain("pick3d")


def test_observation_layout(sim1):
    sim1.reset(np.array([0.0, -5.0, 0.0]), np.array([[2.0, -4.0]]), np.array([6]))
    obs = observation(sim1.state(with_lidar=True))
    sl = observation_slices(1)
    assert obs.shape == (max(s.stop for s in sl.values()),)
    assert obs[sl["goal"]].argmax() == 6
    assert np.allclose(obs[sl["grip_to_obj"]], [2.0 - 0.75, 1.0], atol=1e-5)
    assert np.allclose(obs[sl["obj_to_targ"]], sim1.layout.targets[6] - [2.0, -4.0], atol=1e-5)
    assert np.allclose(obs[sl["grip_to_targ"]].reshape(8, 2), sim1.layout.targets - [0.75, -5.0], atol=1e-5)
    assert len(obs[sl["lidar"]]) == 39


def test_observation_is_in_the_robot_frame(sim1):
    """Turned robot: each displacement equals Pinocchio's grip-site frame applied to the world points (actInv),
    the velocity is MuJoCo's slide velocities turned by the yaw, and the heading is the yaw's cos and sin."""
    domain = make_domain("pick2d", n_objects=1)
    sim1.reset(np.array([1.0, -5.0, 2.2]), np.array([[-1.5, -3.0]]), np.array([3]))
    for _ in range(3):
        sim1.step(np.array([2.0, -1.0, 0.5, -1.0]))
    state = sim1.state(with_lidar=True)
    obs, sl = observation(state), observation_slices(1)
    data = domain.robot.create_data()
    forward_kinematics(domain.robot, data, state.robot)
    grip = frame_placement(domain.robot, data, "grip_site")

    def in_grip_frame(world_xy, origin_xy=None):
        p = grip.actInv(np.r_[world_xy, 0.0])
        return (p - (grip.actInv(np.r_[origin_xy, 0.0]) if origin_xy is not None else 0.0))[:2]

    assert np.allclose(obs[sl["grip_to_obj"]], in_grip_frame(state.objects[0]), atol=1e-5)
    assert np.allclose(obs[sl["grip_to_targ"]].reshape(8, 2), [in_grip_frame(t) for t in state.targets], atol=1e-5)
    assert np.allclose(obs[sl["obj_to_targ"]], in_grip_frame(state.targets[3], state.objects[0]), atol=1e-5)
    yaw = state.robot[2]
    assert np.allclose(obs[sl["heading"]], [np.cos(yaw), np.sin(yaw)], atol=1e-6)
    v_world = sim1.physics.named.data.qvel[["robot_x", "robot_y"]]
    assert np.linalg.norm(v_world) > 0.5  # moving: the check below is not of zeros
    assert np.allclose(obs[sl["velocity"]][:2], grip.rotation[:2, :2].T @ v_world, atol=1e-4)


def test_headless_top_down_image():
    sim = Pick2DSim(2, image_size=112)
    sim.reset(np.array([0.0, -3.0, 0.5]), np.array([[2.0, -5.0], [-3.0, -6.0]]), np.array([1, 5]))
    img = sim.render()
    assert img.shape == (112, 112, 3) and img.dtype == np.uint8 and img.std() > 5


def test_failed_grasp_reveals_which_object_obstructs_it():
    from tamp_ocp.errors import OcpInfeasible
    from tamp_ocp.ocp import Solution
    from tamp_ocp.task import Atom, GroundAction

    domain = make_domain("pick2d", n_objects=3)
    state = domain.reset(domain.make_sim(), sample_problem(3, 0))
    sol = Solution(np.zeros((2, 4)), np.zeros((1, 4)), 0.0, 1, 0.0, 0.3, "infeasible", worst_collision="gripper|obj2@k4.5")
    facts = domain.failure_facts(GroundAction("moveto_and_grasp", ("obj0",)), state, OcpInfeasible("infeasible", {"clear": 0.3}, sol))
    assert facts == {Atom("obstructs", ("obj2", "obj0")), Atom("blocked", ("obj0",))}
    assert domain.failure_facts(GroundAction("transfer", ("obj0", "targ1")), state) == set()


def test_grasp_from_a_start_with_the_object_between_the_fingers():
    """A rollout can stop with the object already between the open fingers, off-centre: the expert slides it to
    the grip site and closes (backing out to the usual pre-grasp would drag it); MuJoCo then holds it."""
    from tamp_ocp.domains.pick2d.actions import between_fingers
    from tamp_ocp.domains.pick2d.symbolic import object_in_robot_frame
    from tamp_ocp.ocp import solve
    from tamp_ocp.task import GroundAction

    domain = make_domain("pick2d", n_objects=1)
    sim = domain.make_sim()
    # robot facing +x; object 0.05 m behind the grip site and 0.18 m to the left of the centre line
    state = domain.reset(sim, Pick2DProblem(np.array([0.0, -5.0, 0.0]), np.array([[0.70, -4.82]]), np.array([3])))
    local = object_in_robot_frame(state, "obj0")
    assert local == pytest.approx([-0.05, 0.18], abs=1e-9)
    assert between_fingers(local, state.robot[3], state.layout)
    assert not between_fingers(local, 0.4, state.layout)  # half-closed fingers: the object overlaps one
    assert not between_fingers(np.array([0.3, 0.18]), state.robot[3], state.layout)  # it would hit a finger tip
    action = GroundAction("moveto_and_grasp", ("obj0",))
    prob, init = domain.build_ocp(action, state)
    assert prob.horizon <= 10 and "pregrasp" not in prob.constraints and "clear_target" not in prob.linearised
    sol = solve(prob, init=init)
    assert sol.success
    domain.execute(sim, sol.xs, record=False)
    after = sim.state()
    assert holding(after, "obj0") and not domain.failed_post(action, after)
    assert np.linalg.norm(after.objects[0] - state.objects[0]) < 0.1  # slid in, not pushed away


def test_over_needs_the_robot_still(sim1):
    """Held at the grip site over targ3: over while the robot is still, not while it moves at 2 m/s (a release
    then lets the object slide off the target)."""
    import dataclasses

    from tamp_ocp.domains.pick2d.symbolic import SETTLED_SPEED

    t = sim1.layout.targets[3]
    sim1.reset(np.array([t[0], t[1] - 0.75, np.pi / 2]), np.array([t]), np.array([3]))
    for _ in range(4):
        sim1.step(np.array([0.0, 0.0, 0.0, 1.0]))
    state = sim1.state()
    assert holding(state, "obj0") and np.linalg.norm(state.robot_velocity[:2]) <= SETTLED_SPEED
    assert over(state, "obj0", "targ3")
    assert not over(dataclasses.replace(state, robot_velocity=np.array([0.0, 2.0, 0.0])), "obj0", "targ3")


def test_pushed_distance_counts_object_travel_with_open_fingers_only():
    """Hand-made configurations (x, y, yaw, opening, obj0 xy, obj1 xy): obj0 shoved 0.5 m twice with the fingers
    open, then carried 2 m with them closed on it, then obj1 shoved 0.25 m: 1.25 m pushed."""
    domain = make_domain("pick2d", n_objects=2)
    o, c = domain.layout.robot.gripper_open, 0.3
    rows = [[0, 0, 0, o, 0.0, 0, 5, 5], [0, 0, 0, o, 0.5, 0, 5, 5], [0, 0, 0, o, 1.0, 0, 5, 5],  # shoved
            [0, 0, 0, c, 1.0, 0, 5, 5], [0, 0, 0, c, 3.0, 0, 5, 5],  # fingers close on obj0, carried
            [0, 0, 0, o, 3.0, 0, 5, 5], [0, 0, 0, o, 3.0, 0, 5, 5.25]]  # released, then obj1 shoved
    assert domain.pushed_distance(np.array(rows)) == pytest.approx(1.25)
    assert domain.pushed_distance(np.array(rows[:1])) == 0.0


def test_held_objects_is_the_holding_predicate_on_configurations():
    """held_objects on configuration rows against the symbolic holding(state, o) on the same states: random
    robot poses about obj0 and random openings, both outcomes seen."""
    domain = make_domain("pick2d", n_objects=2)
    L, rng = domain.layout, np.random.default_rng(0)
    rows, expected = [], []
    for _ in range(300):
        objects = rng.uniform(-5, 5, size=(2, 2))
        yaw = rng.uniform(-np.pi, np.pi)
        grip = objects[0] + rng.normal(scale=0.2, size=2)
        robot = np.array([*(grip - L.robot.grip_offset * np.array([np.cos(yaw), np.sin(yaw)])), yaw,
                          rng.uniform(L.robot.gripper_closed, L.robot.gripper_open)])
        state = Pick2DState(robot, np.zeros(3), objects, np.array([0, 1]), L.targets, L)
        rows.append(np.r_[robot, objects.ravel()])
        expected.append([holding(state, f"obj{i}") for i in range(2)])
    held = domain.held_objects(np.array(rows))
    assert held.shape == (300, 2) and np.array_equal(held, np.array(expected))
    assert held[:, 0].any() and not held[:, 0].all()


def test_unheld_distance_also_counts_an_object_dragged_with_closed_fingers():
    """Hand-made rows (x, y, yaw, opening, obj0 xy, obj1 xy): obj0 nudged 0.1 m with open fingers, then held and
    carried 2 m while it pushes obj1 ahead of it, then released and obj1 shoved 0.5 m: the open-fingers measure
    counts 0.1 + 0.25 m (the step at which the fingers open is not open at both ends), the unheld one 0.1 + 2 + 0.5 m."""
    domain = make_domain("pick2d", n_objects=2)
    o, c, g = domain.layout.robot.gripper_open, domain.layout.robot.gripper_closed, domain.layout.robot.grip_offset
    rows = np.array([[0, 0, 0, o, g, 0, g + 0.7, 0], [0, 0, 0, o, g + 0.1, 0, g + 0.7, 0], [0, 0, 0, c, g + 0.1, 0, g + 0.7, 0],
                     [1, 0, 0, c, 1 + g + 0.1, 0, 1 + g + 0.7, 0], [2, 0, 0, c, 2 + g + 0.1, 0, 2 + g + 0.7, 0],
                     [2, 0, 0, o, 2 + g + 0.1, 0, 2 + g + 0.7, 0.25], [2, 0, 0, o, 2 + g + 0.1, 0, 2 + g + 0.7, 0.5]])
    assert domain.held_objects(rows).tolist() == [[False, False]] * 2 + [[True, False]] * 3 + [[False, False]] * 2
    assert domain.pushed_distance(rows) == pytest.approx(0.35)
    assert domain.unheld_distance(rows) == pytest.approx(2.6)

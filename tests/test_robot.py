"""Robot layer: CasADi kinematics vs Pinocchio, coal distances vs geometry, distance gradients vs finite differences."""

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
import pytest

from tamp_ocp.errors import ConfigError
from tamp_ocp.robot import (
    Scene,
    SymbolicKinematics,
    broad_phase,
    build_planar_gripper_robot,
    distance_gradient,
    forward_kinematics,
    frame_jacobian,
    geometry_placements,
    pair_distance,
    robot_scene_distances,
)


def random_arm(seed=0) -> pin.Model:
    """A 5-joint chain with every supported joint type and random placements."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    joints = [pin.JointModelRX(), pin.JointModelPY(), pin.JointModelRevoluteUnaligned(*(rng.normal(size=3) / np.linalg.norm(rng.normal(size=3)))),
              pin.JointModelRZ(), pin.JointModelPrismaticUnaligned(*(np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])))]
    for i, j in enumerate(joints):
        M = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        parent = model.addJoint(parent, j, M, f"j{i}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, 0, pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)), pin.FrameType.OP_FRAME))
    return model


@pytest.mark.parametrize("model_fn,frame", [(random_arm, "tool"), (lambda: build_planar_gripper_robot().model, "grip_site")])
def test_casadi_kinematics_matches_pinocchio(model_fn, frame):
    model = model_fn()
    data = model.createData()
    kin = SymbolicKinematics(model)
    fk = kin.frame_function(frame)
    q_sym = ca.SX.sym("q", model.nq)
    p_sym, _ = fk(q_sym)
    jac = ca.Function("position_jacobian", [q_sym], [ca.jacobian(p_sym, q_sym)])
    rng = np.random.default_rng(1)
    fid = model.getFrameId(frame)
    for _ in range(10):
        q = rng.uniform(-2, 2, model.nq)
        p, R = fk(q)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(np.array(p).ravel(), data.oMf[fid].translation, atol=1e-12)
        assert np.allclose(np.array(R), data.oMf[fid].rotation, atol=1e-12)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        assert np.allclose(np.array(jac(q)), J, atol=1e-12)


def test_unknown_frame_names_the_choices():
    kin = SymbolicKinematics(build_planar_gripper_robot().model)
    with pytest.raises(ConfigError, match="grip_site"):
        kin.frame_function("no_such_frame")


def test_frame_jacobian_matches_finite_differences():
    robot = build_planar_gripper_robot()
    data = robot.create_data()
    q = np.array([0.3, -1.0, 0.8, 0.4])
    J = frame_jacobian(robot, data, q, "grip_site")
    eps = 1e-6
    for i in range(robot.nq):
        dq = np.zeros(robot.nq)
        dq[i] = eps
        forward_kinematics(robot, data, q + dq)
        p1 = data.data.oMf[robot.frame_id("grip_site")].translation.copy()
        forward_kinematics(robot, data, q - dq)
        p0 = data.data.oMf[robot.frame_id("grip_site")].translation.copy()
        assert np.allclose((p1 - p0) / (2 * eps), J[:, i], atol=1e-7)


def test_body_to_cylinder_distance_is_the_circle_gap_and_gradient_matches_finite_differences():
    robot = build_planar_gripper_robot()
    data = robot.create_data()
    scene = Scene()
    scene.add("post", coal.Cylinder(0.3, 2.0), pin.SE3(np.eye(3), np.array([-2.0, 0.5, 0.0])))
    q = np.array([0.0, 0.0, 0.0, 0.55])  # gripper points away from the post (+x), so the body is closest
    forward_kinematics(robot, data, q)
    w = [w for w in robot_scene_distances(robot, data, scene) if w.geometry == "body"][0]
    assert w.distance == pytest.approx(np.hypot(2.0, 0.5) - 0.4 - 0.3, abs=1e-6)
    g = distance_gradient(robot, data, w)
    for q_test in (q, np.array([0.2, -0.3, 2.5, 0.55]), np.array([-1.5, 0.3, 0.4, 0.55])):  # the last penetrates
        forward_kinematics(robot, data, q_test)
        for w in robot_scene_distances(robot, data, scene):
            g = distance_gradient(robot, data, w)
            for i in range(3):
                dq = np.zeros(4)
                dq[i] = 1e-4
                forward_kinematics(robot, data, q_test + dq)
                d1 = [x for x in robot_scene_distances(robot, data, scene) if x.geometry == w.geometry][0].distance
                forward_kinematics(robot, data, q_test - dq)
                d0 = [x for x in robot_scene_distances(robot, data, scene) if x.geometry == w.geometry][0].distance
                # EPA's penetration witness is approximate, GJK's separation witness exact
                assert (d1 - d0) / 2e-4 == pytest.approx(g[i], abs=2e-3 if w.distance < 0 else 1e-4)
            forward_kinematics(robot, data, q_test)


def test_broad_phase_keeps_every_pair_within_reach_against_brute_force_coal():
    """The vectorised broad phase (bounding spheres and world AABBs) against coal on every pair: the same witnesses
    within max_distance, penetrating pairs included; an obstacle added after a query is seen; the broad phase of a
    batch of configurations (as a trajectory's collision term asks it) is that of each one."""
    base = build_planar_gripper_robot()
    robot = base.with_attached("held", coal.Cylinder(0.15, 2.0), "grip_site", pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.0])))
    data = robot.create_data()
    scene = Scene()
    scene.add("wall", coal.Box(0.2, 6.0, 2.0), pin.SE3(np.eye(3), np.array([2.5, 0.0, 0.0])))
    scene.add("slanted", coal.Box(3.0, 0.2, 2.0), pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.7])), np.array([-1.0, 1.5, 0.0])))
    scene.add("post", coal.Cylinder(0.3, 2.0), pin.SE3(np.eye(3), np.array([0.5, -1.5, 0.0])))
    rng = np.random.default_rng(0)

    def brute(max_distance):
        out = []
        for gi, g in enumerate(robot.geometry.geometryObjects):
            M = data.geometry.oMg[gi]
            for ob in scene.obstacles:
                d, *_ = pair_distance(g.geometry, coal.Transform3s(M.rotation, M.translation), ob.shape, ob.transform)
                if d <= max_distance:
                    out.append((g.name, ob.name, d))
        return sorted(out)

    kept = within = 0
    placements = []
    for i in range(60):
        if i == 30:
            scene.add("late", coal.Cylinder(0.4, 2.0), pin.SE3(np.eye(3), np.array([-2.0, -1.0, 0.0])))
        q = np.array([rng.uniform(-3, 3), rng.uniform(-2.5, 2.5), rng.uniform(-np.pi, np.pi), 0.55])
        forward_kinematics(robot, data, q)
        if i >= 30:
            placements.append(geometry_placements(data))
        for max_distance in (0.05, 0.55, np.inf):
            fast = sorted((w.geometry, w.obstacle, w.distance) for w in robot_scene_distances(robot, data, scene, max_distance))
            expected = brute(max_distance)
            assert [(a, b) for a, b, _ in fast] == [(a, b) for a, b, _ in expected], (q, max_distance)
            assert np.allclose([d for *_, d in fast], [d for *_, d in expected], atol=1e-9)
            kept += len(fast)
            within += sum(d < 0 for *_, d in fast)
    assert within > 0 and kept > 0  # the draws include penetrating pairs and pairs within reach
    assert any(w.obstacle == "late" for w in robot_scene_distances(robot, data, scene))
    R, t = np.array([R for R, _ in placements]), np.array([t for _, t in placements])
    batch = broad_phase(robot, scene, R, t, 0.55)
    assert batch.shape == (30, len(robot.geometry.geometryObjects), len(scene.obstacles))
    assert all((batch[k] == broad_phase(robot, scene, R[k], t[k], 0.55)).all() for k in range(30))
    assert 0 < batch.sum() < batch.size  # some pairs ruled out, some kept

"""How far from ``ready`` a straight grasp still holds in MuJoCo (docs/notes/learning_robosuite.md): the hand offset
along or across the fingers' closing axis, or tilted about it or about the other horizontal axis, held through a
resolved-rate descent to the expert's grasp point, then 15 steps closing and a 15 cm lift; held and lifted out of
6 problems (seeds 1000-1005) per object and variant.

    python sweeps/grasp_tolerance.py grasp_tolerance.json      # about 8 minutes on one core
"""

import json
import sys

import numpy as np
import pinocchio as pin

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite.actions import ARM, grasp_point, grasp_rotations
from tamp_ocp.domains.robosuite.symbolic import holding, lifted, top
from tamp_ocp.robot.kinematics import inverse_kinematics

VARIANTS = ([("exact", (0, 0), (0, 0))] + [(f"along {d}", (d, 0), (0, 0)) for d in (0.015, 0.025, 0.035)]
            + [(f"across {d}", (0, d), (0, 0)) for d in (0.015, 0.025, 0.035)]
            + [(f"tilt_fingers {a}", (0, 0), (a, 0)) for a in (0.25, 0.35, 0.45)]
            + [(f"tilt_other {a}", (0, 0), (0, a)) for a in (0.25, 0.35, 0.45)])


def grasp(domain, sim, problem, o: str, offset=(0.0, 0.0), tilt=(0.0, 0.0)) -> bool:
    """``offset`` (m) along the grip's x (the fingers' closing axis) and y; ``tilt`` (rad) about them."""
    robot = domain.robot
    data, frame = robot.model.createData(), robot.frame_id("grip_site")
    state = domain.reset(sim, problem)
    R0 = grasp_rotations(state, o, robot)[0]
    R = R0 @ pin.exp3(np.array([tilt[0], 0.0, 0.0])) @ pin.exp3(np.array([0.0, tilt[1], 0.0]))
    shift = R0[:, 0] * offset[0] + R0[:, 1] * offset[1]
    shift[2] = 0.0
    above = np.r_[state.object_centre(state.names.index(o))[:2], top(state, o) + 0.08] + shift
    q, _ = inverse_kinematics(robot, robot.create_data(), "grip_site", pin.SE3(R, above), state.robot, dofs=ARM)
    state = sim.reset(q[:7], problem.positions, problem.yaws)
    target = grasp_point(state, o, domain.ocp) + shift

    def step(p, close):
        q = np.r_[sim.state().robot[:7], 0.0]
        pin.framesForwardKinematics(robot.model, data, q)
        pin.computeJointJacobians(robot.model, data, q)
        M = data.oMf[frame]
        e = np.r_[p - M.translation, pin.log3(R @ M.rotation.T)]
        J = pin.getFrameJacobian(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:, :7]
        qd = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), 4.0 * e)
        sim.step(np.r_[np.clip(qd / sim.velocity_scale, -1, 1), 1.0 if close else -1.0])

    start = state.grip_pos.copy()
    for t in range(1, 31):
        step(start + t / 30 * (target - start), False)
    for _ in range(15):
        step(target, True)
    for t in range(1, 31):
        step(target + np.array([0.0, 0.0, 0.005 * t]), True)
    return bool(holding(sim.state(), o) and lifted(sim.state(), o))


def main(out: str) -> None:
    result = {}
    for o in ("cereal", "milk"):
        domain = make_domain("robosuite", objects=[o])
        sim = domain.make_sim()
        for name, offset, tilt in VARIANTS:
            held = sum(grasp(domain, sim, domain.sample_problem(s), o, offset, tilt) for s in range(1000, 1006))
            result[f"{o} {name}"] = held
            print(f"{o} {name}: {held}/6", flush=True)
    with open(out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "grasp_tolerance.json")

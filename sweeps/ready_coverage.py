"""Which yaws of ``ready`` a robosuite run's task data covers (docs/notes/learning_robosuite.md#the-expert-pregrasp-yaw):
the D_task and D_neg rows at which the open gripper points down over an object (within READY_XY of its axis,
READY_HEIGHT above its top, tilted at most 0.25 rad), counted by the fingers' yaw off the object's narrow side
(``finger_misalignment``), by source and label. Each row's grip-site rotation comes from Pinocchio's kinematics
at its joint angles, the object's from the observation's axes.

    python sweeps/ready_coverage.py RUN/datasets --objects 2 --out ready_coverage.json
"""

import argparse
import json
from collections import Counter

import numpy as np
import pinocchio as pin

from tamp_ocp.data.datasets import Dataset
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite.observation import observation_slices
from tamp_ocp.domains.robosuite.symbolic import READY_HEIGHT, READY_XY

BANDS = (0.0, 0.1, 0.25, 0.45, 0.8, np.pi / 2 + 1e-9)  # rad


def yaw_off_narrow_side(R_grip: np.ndarray, R_obj: np.ndarray, shape) -> float:
    """finger_misalignment from rotations: the angle about the vertical between the site's x axis and the
    object's narrowest roughly horizontal axis (0 for a cylinder)."""
    if shape.kind == "cylinder":
        return 0.0
    R = R_obj @ shape.rot_in_body
    horizontal = [k for k in range(3) if abs(R[2, k]) < 0.7]
    a = R[:, min(horizontal, key=lambda k: shape.half[k]) if horizontal else 0]
    f = R_grip[:, 0]
    angle = np.arctan2(f[1], f[0]) - np.arctan2(a[1], a[0])
    return float(abs((angle + np.pi / 2) % np.pi - np.pi / 2))


def coverage(datasets: str, n_objects: int) -> dict:
    domain = make_domain("robosuite", n_objects=n_objects)
    shapes = domain.make_sim().state().shapes
    model, site = domain.robot.model, domain.robot.frame_id("grip_site")
    data = model.createData()
    sl, out = observation_slices(n_objects), {}
    for name in ("D_task", "D_neg"):
        for source, buffer in Dataset(name).load(datasets).buffers.items():
            rows = buffer[:len(buffer)]
            obs = rows["observation"].numpy()
            actions, objects = rows["action"].view(-1).numpy(), rows["object"].view(-1).numpy()
            counts = Counter()
            for o, a, ob in zip(obs, actions, objects):
                if o[sl["gripper"]][0] >= 0:
                    continue
                pin.framesForwardKinematics(model, data, np.r_[o[sl["q"]], 0.0].astype(float))
                R_grip = data.oMf[site].rotation
                if R_grip[2, 2] > -np.cos(0.25):
                    continue
                to_obj, axes = o[sl["grip_to_obj"]].reshape(-1, 3), o[sl["obj_axes"]].reshape(-1, 3, 3)
                for i in range(n_objects):
                    R_obj = R_grip @ axes[i].T  # the observation holds R_gripᵀ R_obj's columns one after another
                    above = -to_obj[i, 2] - shapes[i].half_height(R_obj)
                    if np.linalg.norm(to_obj[i, :2]) > READY_XY or not READY_HEIGHT[0] <= above <= READY_HEIGHT[1]:
                        continue
                    band = int(np.searchsorted(BANDS, yaw_off_narrow_side(R_grip, R_obj, shapes[i]), side="right")) - 1
                    label = f"{domain.ACTIONS[int(a)]}({domain.names[int(ob)]})"
                    counts[f"over {domain.names[i]}, yaw {BANDS[band]:.2f}-{BANDS[band + 1]:.2f}: {label}"] += 1
            out[f"{name}/{source}"] = dict(sorted(counts.items()))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", help="a run's datasets folder (RUN/datasets)")
    parser.add_argument("--objects", type=int, default=2)
    parser.add_argument("--out", default="ready_coverage.json")
    args = parser.parse_args()
    result = coverage(args.datasets, args.objects)
    for key, counts in result.items():
        print(key)
        for row, n in counts.items():
            print(f"  {row}: {n}")
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()

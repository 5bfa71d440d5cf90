"""Which yaws of ``ready`` a robosuite run's task data covers, and which inputs keep the task net from grasping
where the policy hovers (docs/notes/learning_robosuite.md#the-expert-pregrasp-yaw).

Coverage: the D_task and D_neg rows at which the open gripper points down over an object (within READY_XY of its
axis, READY_HEIGHT above its top, tilted at most 0.25 rad), counted by the fingers' yaw off the object's narrow side
(``finger_misalignment``), by source and label. Each row's grip-site rotation comes from Pinocchio's kinematics at
its joint angles, the object's from the observation's axes.

Hover inputs (``--hover CHECKPOINT --seeds S,...``): the policy alone on those problems; at every step where the
other objects are in their bins, ``ready(o)`` holds and the task net still picks ``moveto(o)``, each observation
slice in turn is replaced by that of the nearest D_task row labelled ``grasp(o)`` at a ready state (nearest by o's
translation and axes), and the task net's grasp − moveto margin is recomputed (median over up to 40 such steps).

    python sweeps/ready_coverage.py RUN/datasets --objects 2 --out ready_coverage.json
    python sweeps/ready_coverage.py RUN/datasets --objects 2 --hover RUN/checkpoint.pt --seeds 1000006,1000008 --object cereal
"""

import argparse
import json
from collections import Counter

import numpy as np
import pinocchio as pin
import torch

from tamp_ocp.data.datasets import Dataset
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite import symbolic
from tamp_ocp.domains.robosuite.observation import observation_slices
from tamp_ocp.domains.robosuite.symbolic import READY_HEIGHT, READY_XY

BANDS = (0.0, 0.1, 0.25, 0.45, 0.8, np.pi / 2 + 1e-9)  # rad
HOVERS_USED = 40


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


class ReadyGeometry:
    """Per observation row: for each object, whether the open gripper points down over it (the position and tilt
    clauses of ``ready``) and the fingers' yaw off its narrow side (rad)."""

    def __init__(self, domain):
        self.n, self.shapes, self.sl = domain.n_objects, domain.make_sim().state().shapes, observation_slices(domain.n_objects)
        self.model, self.site = domain.robot.model, domain.robot.frame_id("grip_site")
        self.data = self.model.createData()

    def __call__(self, o: np.ndarray) -> list[tuple[bool, float]]:
        sl = self.sl
        pin.framesForwardKinematics(self.model, self.data, np.r_[o[sl["q"]], 0.0].astype(float))
        R_grip = self.data.oMf[self.site].rotation
        if o[sl["gripper"]][0] >= 0 or R_grip[2, 2] > -np.cos(0.25):
            return [(False, 0.0)] * self.n
        to_obj, axes, out = o[sl["grip_to_obj"]].reshape(-1, 3), o[sl["obj_axes"]].reshape(-1, 3, 3), []
        for i in range(self.n):
            R_obj = R_grip @ axes[i].T  # the observation holds R_gripᵀ R_obj's columns one after another
            above = -to_obj[i, 2] - self.shapes[i].half_height(R_obj)
            over = np.linalg.norm(to_obj[i, :2]) <= READY_XY and READY_HEIGHT[0] <= above <= READY_HEIGHT[1]
            out.append((bool(over), yaw_off_narrow_side(R_grip, R_obj, self.shapes[i])))
        return out


def rows_of(dataset: Dataset) -> dict:
    return {source: buffer[:len(buffer)] for source, buffer in dataset.buffers.items()}


def coverage(domain, datasets: str) -> dict:
    geometry, out = ReadyGeometry(domain), {}
    for name in ("D_task", "D_neg"):
        for source, rows in rows_of(Dataset(name).load(datasets)).items():
            counts = Counter()
            for o, a, ob in zip(rows["observation"].numpy(), rows["action"].view(-1).tolist(), rows["object"].view(-1).tolist()):
                for i, (over, yaw) in enumerate(geometry(o)):
                    if over:
                        band = int(np.searchsorted(BANDS, yaw, side="right")) - 1
                        counts[f"over {domain.names[i]}, yaw {BANDS[band]:.2f}-{BANDS[band + 1]:.2f}: {domain.ACTIONS[a]}({domain.names[ob]})"] += 1
            out[f"{name}/{source}"] = dict(sorted(counts.items()))
    return out


def hover_inputs(domain, datasets: str, checkpoint: str, seeds: list[int], o: str) -> dict:
    from tamp_ocp.envs import DomainEnv
    from tamp_ocp.policy import PolicySpec, net_from_weights
    from tamp_ocp.runtime import load_checkpoint, policy_from_checkpoint
    from tamp_ocp.workers import published_weights

    state = load_checkpoint(checkpoint)
    task = net_from_weights(PolicySpec.from_saved(state["spec"]), "task", published_weights(state["trainers"]["task"]))
    policy, i, moveto, grasp = policy_from_checkpoint(state), domain.names.index(o), domain.ACTIONS.index("moveto"), domain.ACTIONS.index("grasp")
    others = [x for x in domain.names if x != o]
    hovers, current = [], {}

    def watch(td):  # one argument: TorchRL's rollout reads a callable's signature
        out = policy(td)
        s = current["env"].state
        if (all(symbolic.inbin(s, x) for x in others) and symbolic.ready(s, o, domain.ready_yaw or symbolic.READY_YAW)
                and int(out["plan", "action"]) == moveto and int(out["plan", "object"]) == i):
            hovers.append(td["observation"].view(-1).numpy().copy())
        return out

    for seed in seeds:
        env = current["env"] = DomainEnv(domain, max_steps=domain_max_steps(domain), problems=[domain.sample_problem(seed)])
        with torch.no_grad():
            env.rollout(env.max_steps, watch, break_when_any_done=True)
    if not hovers:
        return {"hover_steps": 0}
    geometry, ready_grasps = ReadyGeometry(domain), []
    for rows in rows_of(Dataset("D_task").load(datasets)).values():
        obs, a, ob = rows["observation"].numpy(), rows["action"].view(-1).numpy(), rows["object"].view(-1).numpy()
        for r in np.flatnonzero((a == grasp) & (ob == i)):
            over, yaw = geometry(obs[r])[i]
            if over and yaw <= (domain.ready_yaw or symbolic.READY_YAW):
                ready_grasps.append(obs[r])
    R, sl = np.stack(ready_grasps), observation_slices(domain.n_objects)
    entries = {n: np.arange(sl[n].start, sl[n].stop) for n in ("grip_to_obj", "obj_axes")}
    key = np.r_[entries["grip_to_obj"].reshape(-1, 3)[i], entries["obj_axes"].reshape(-1, 9)[i]]
    weight = np.r_[[1 / 0.3] * 3, [1.0] * 9]

    def margin(x):
        with torch.no_grad():
            logits = task(torch.as_tensor(np.asarray(x, np.float32)[None]))[0][0].numpy()
        return float(logits[grasp] - logits[moveto])

    H = np.stack(hovers)
    used = H[np.linspace(0, len(H) - 1, min(HOVERS_USED, len(H))).astype(int)]
    swapped, at_hover, at_neighbour = {n: [] for n in sl}, [], []
    for h in used:
        r = R[np.argmin(np.linalg.norm((R[:, key] - h[key]) * weight, axis=1))]
        at_hover.append(margin(h))
        at_neighbour.append(margin(r))
        for n in sl:
            x = h.copy()
            x[sl[n]] = r[sl[n]]
            swapped[n].append(margin(x))
    return {"hover_steps": len(H), "used": len(used), "ready_grasp_rows": len(R), "margin_at_hover": float(np.median(at_hover)),
            "margin_at_nearest_ready_grasp": float(np.median(at_neighbour)),
            "margin_with_slice_of_nearest": {n: float(np.median(v)) for n, v in swapped.items()}}


def domain_max_steps(domain) -> int:
    return 300 * domain.n_objects  # as robosuite_2obj's eval.max_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", help="a run's datasets folder (RUN/datasets)")
    parser.add_argument("--objects", type=int, default=2)
    parser.add_argument("--ready-yaw", type=float, default=0.785, help="domain.ready_yaw of the run")
    parser.add_argument("--hover", metavar="CHECKPOINT", help="also the hover inputs of this checkpoint's policy")
    parser.add_argument("--seeds", default="", help="problems for --hover, comma-separated")
    parser.add_argument("--object", default="cereal", help="the object whose pre-grasp the policy hovers at")
    parser.add_argument("--out", default="ready_coverage.json")
    args = parser.parse_args()
    domain = make_domain("robosuite", n_objects=args.objects, ready_yaw=args.ready_yaw)
    result = {"coverage": coverage(domain, args.datasets)}
    for key, counts in result["coverage"].items():
        print(key)
        for row, n in counts.items():
            print(f"  {row}: {n}")
    if args.hover:
        result["hover"] = hover_inputs(domain, args.datasets, args.hover, [int(s) for s in args.seeds.split(",") if s], args.object)
        print(json.dumps(result["hover"], indent=1))
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()

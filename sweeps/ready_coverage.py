"""Which yaws of ``ready`` a robosuite run's data covers, what the policy does where it hovers, and which inputs keep
the task net from grasping there (docs/notes/learning_robosuite.md#the-expert-pregrasp-yaw and
#q_task-order-the-planners-answer-the-first-minutes).

Coverage: the D_task and D_neg rows at which the open gripper points down over an object (within READY_XY of its
axis, READY_HEIGHT above its top, tilted at most 0.25 rad), counted by the fingers' yaw off the object's narrow side
(``finger_misalignment``), by source and label; and the D_motion rows of ``moveto(o)`` and ``grasp(o)`` there, by yaw,
with the median rate at which their labelled command turns the fingers toward (−) or away from (+) the narrow side.
Each row's grip-site rotation comes from Pinocchio's kinematics at its joint angles, the object's from the
observation's lines (``primitive_axes``: up to the box's symmetries, which neither clause sees).

Trace (``--trace CHECKPOINT --seeds S,...``): the policy alone on those problems, step by step: the task choice,
``ready(o)``, the fingers' yaw off o's narrow side, the yaw rate its motion command gives (rad per unit of command,
through Pinocchio), the hand's tilt and its offset from o's axis; per problem the choices run-length coded and the
final ``moveto(o)`` every 25 steps.

Queue (``--queue CHECKPOINT``): the Q_task a checkpoint saved, by origin and priority, with the range of the
arrival numbers still waiting: served oldest first, a rollout state pushed after the smallest of them was never
planned.

Hover inputs (``--hover CHECKPOINT --seeds S,...``): the policy alone on those problems; at every step where the
other objects are in their bins, ``ready(o)`` holds and the task net still picks ``moveto(o)``, each observation
slice in turn is replaced by that of the nearest D_task row labelled ``grasp(o)`` at a ready state (nearest by o's
translation and lines), and the task net's grasp − moveto margin is recomputed (median over up to 40 such steps).

    python sweeps/ready_coverage.py RUN/datasets --objects 2 --out ready_coverage.json
    python sweeps/ready_coverage.py RUN/datasets --objects 2 --hover RUN/checkpoint.pt --seeds 1000006,1000008 --object cereal
    python sweeps/ready_coverage.py RUN/datasets --objects 2 --trace RUN/checkpoint.pt --seeds 1000000,1000017 --queue RUN/checkpoint.pt
"""

import argparse
import itertools
import json
from collections import Counter, defaultdict

import numpy as np
import pinocchio as pin
import torch

from tamp_ocp.data.datasets import Dataset
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite import symbolic
from tamp_ocp.domains.robosuite.observation import observation_slices, primitive_axes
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

    def rotation(self, q: np.ndarray) -> np.ndarray:
        """The grip site's world rotation (3, 3) at the arm's joint angles q (7,)."""
        pin.framesForwardKinematics(self.model, self.data, np.r_[q, 0.0].astype(float))
        return self.data.oMf[self.site].rotation.copy()

    def yaw(self, o: np.ndarray, i: int, q: np.ndarray | None = None) -> float:
        """The fingers' yaw off object i's narrow side (rad), whatever the gripper's state; at joint angles q instead of
        the observation's, the object where the observation has it."""
        R_grip = self.rotation(o[self.sl["q"]])
        R_obj = self.object_rotation(R_grip, o[self.sl["obj_lines"]].reshape(-1, 12)[i], i)
        return yaw_off_narrow_side(R_grip if q is None else self.rotation(q), R_obj, self.shapes[i])

    def object_rotation(self, R_grip: np.ndarray, lines: np.ndarray, i: int) -> np.ndarray:
        """A world rotation of object i's body (3, 3) that its observation ``lines`` (12,) cannot tell from its own."""
        return R_grip @ primitive_axes(lines, self.shapes[i].kind) @ self.shapes[i].rot_in_body.T

    def yaw_rate(self, o: np.ndarray, u: np.ndarray, i: int, eps: float = 1e-3) -> float:
        """d(yaw off object i's narrow side)/d(command) along the motion command u (8,): negative turns the fingers
        toward the narrow side (a forward difference, the object held still)."""
        q = o[self.sl["q"]].astype(float)
        return (self.yaw(o, i, q + eps * np.asarray(u, float)[:7]) - self.yaw(o, i)) / eps

    def __call__(self, o: np.ndarray) -> list[tuple[bool, float]]:
        sl = self.sl
        R_grip = self.rotation(o[sl["q"]])
        if o[sl["gripper"]][0] >= 0 or R_grip[2, 2] > -np.cos(0.25):
            return [(False, 0.0)] * self.n
        to_obj, lines, out = o[sl["grip_to_obj"]].reshape(-1, 3), o[sl["obj_lines"]].reshape(-1, 12), []
        for i in range(self.n):
            R_obj = self.object_rotation(R_grip, lines[i], i)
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


def motion_coverage(domain, datasets: str, o: str) -> dict:
    """The D_motion rows of moveto(o) and grasp(o) over o, by the fingers' yaw: count and median label yaw rate."""
    geometry, i = ReadyGeometry(domain), domain.names.index(o)
    rows, out = rows_of(Dataset("D_motion").load(datasets))["optimal"], {}
    for name in ("moveto", "grasp"):
        bands = defaultdict(list)
        mask = (rows["action"].numpy() == domain.ACTIONS.index(name)) & (rows["object"].numpy() == i)
        for obs, u in zip(rows["observation"].numpy()[mask], rows["control"].numpy()[mask]):
            over, yaw = geometry(obs)[i]
            if over:
                band = int(np.searchsorted(BANDS, yaw, side="right")) - 1
                bands[f"yaw {BANDS[band]:.2f}-{BANDS[band + 1]:.2f}"].append(geometry.yaw_rate(obs, u, i))
        out[f"D_motion {name}({o})"] = {b: {"rows": len(v), "median_yaw_rate": float(np.median(v))} for b, v in sorted(bands.items())}
    return out


def policy_steps(domain, checkpoint: str, seeds: list[int], visit) -> None:
    """The checkpoint's policy alone on each seed's problem (``domain_max_steps``); ``visit(seed, t, state,
    observation (d,), out)`` at every step, ``out`` the policy's TensorDict (``action``, ``("plan", "action")``, ...)."""
    from tamp_ocp.envs import DomainEnv
    from tamp_ocp.runtime import load_checkpoint, policy_from_checkpoint

    policy, current = policy_from_checkpoint(load_checkpoint(checkpoint)), {}

    def watch(td):  # one argument: TorchRL's rollout reads a callable's signature
        out = policy(td)
        visit(current["seed"], current["t"], current["env"].state, td["observation"].view(-1).numpy().copy(), out)
        current["t"] += 1
        return out

    for seed in seeds:
        env = current["env"] = DomainEnv(domain, max_steps=domain_max_steps(domain), problems=[domain.sample_problem(seed)])
        current.update(seed=seed, t=0)
        with torch.no_grad():
            env.rollout(env.max_steps, watch, break_when_any_done=True)


def trace(domain, checkpoint: str, seeds: list[int], o: str) -> dict:
    i, sl, yaw_tol = domain.names.index(o), observation_slices(domain.n_objects), domain.ready_yaw or symbolic.READY_YAW
    geometry, steps = ReadyGeometry(domain), []

    def visit(seed, t, s, obs, out):
        R_grip = geometry.rotation(obs[sl["q"]])
        to = obs[sl["grip_to_obj"]].reshape(-1, 3)[i]
        steps.append({"seed": seed, "t": t, "action": domain.ACTIONS[int(out["plan", "action"])],
                      "object": domain.names[int(out["plan", "object"])], "ready": bool(symbolic.ready(s, o, yaw_tol)),
                      "others_in_bins": all(symbolic.inbin(s, x) for x in domain.names if x != o),
                      "yaw": geometry.yaw(obs, i), "yaw_rate": geometry.yaw_rate(obs, out["action"].view(-1).numpy(), i),
                      "tilt": float(np.arccos(np.clip(-R_grip[2, 2], -1.0, 1.0))), "xy": float(np.linalg.norm(to[:2])),
                      "z": float(-to[2])})

    policy_steps(domain, checkpoint, seeds, visit)
    for seed, group in itertools.groupby(steps, key=lambda r: r["seed"]):
        runs = [(k, list(g)) for k, g in itertools.groupby(group, key=lambda r: (r["action"], r["object"]))]
        print(seed, " ".join(f"{a}({b})x{len(g)}" for (a, b), g in runs))
        final = [g for (a, b), g in runs if a == "moveto" and b == o and g[-1]["others_in_bins"]]
        for r in (final[-1][::25] if final else []):
            print(f"   t={r['t']:3d} ready={int(r['ready'])} yaw={r['yaw']:.2f} rate={r['yaw_rate']:+.3f} "
                  f"tilt={r['tilt']:.2f} xy={100 * r['xy']:.1f} cm z={100 * r['z']:.1f} cm")
    return {"steps": steps}


def queue_arrivals(checkpoint: str) -> dict:
    from tamp_ocp.runtime import load_checkpoint

    entries, groups = load_checkpoint(checkpoint)["q_task"], defaultdict(list)
    for neg_priority, arrival, item in entries:
        groups[f"{item.origin} at priority {-neg_priority:g}"].append(abs(arrival))
    out = {"waiting": len(entries), "pushed": max((abs(a) for _, a, _ in entries), default=-1) + 1,
           **{k: {"waiting": len(v), "arrival_min": min(v), "arrival_median": int(np.median(v)), "arrival_max": max(v)}
              for k, v in sorted(groups.items())}}
    print(json.dumps(out, indent=1))
    return out


def hover_inputs(domain, datasets: str, checkpoint: str, seeds: list[int], o: str) -> dict:
    from tamp_ocp.policy import PolicySpec, net_from_weights
    from tamp_ocp.runtime import load_checkpoint
    from tamp_ocp.workers import published_weights

    state = load_checkpoint(checkpoint)
    task = net_from_weights(PolicySpec.from_saved(state["spec"]), "task", published_weights(state["trainers"]["task"]))
    i, moveto, grasp = domain.names.index(o), domain.ACTIONS.index("moveto"), domain.ACTIONS.index("grasp")
    others = [x for x in domain.names if x != o]
    hovers = []

    def visit(seed, t, s, obs, out):
        if (all(symbolic.inbin(s, x) for x in others) and symbolic.ready(s, o, domain.ready_yaw or symbolic.READY_YAW)
                and int(out["plan", "action"]) == moveto and int(out["plan", "object"]) == i):
            hovers.append(obs)

    policy_steps(domain, checkpoint, seeds, visit)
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
    entries = {n: np.arange(sl[n].start, sl[n].stop) for n in ("grip_to_obj", "obj_lines")}
    key = np.r_[entries["grip_to_obj"].reshape(-1, 3)[i], entries["obj_lines"].reshape(-1, 12)[i]]
    weight = np.r_[[1 / 0.3] * 3, [1.0] * 12]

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
    parser.add_argument("--trace", metavar="CHECKPOINT", help="also this checkpoint's policy alone on --seeds, step by step")
    parser.add_argument("--queue", metavar="CHECKPOINT", help="also the arrivals still waiting in this checkpoint's Q_task")
    parser.add_argument("--object", default="cereal", help="the object whose pre-grasp the policy hovers at")
    parser.add_argument("--out", default="ready_coverage.json")
    args = parser.parse_args()
    domain = make_domain("robosuite", n_objects=args.objects, ready_yaw=args.ready_yaw)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    result = {"coverage": {**coverage(domain, args.datasets), **motion_coverage(domain, args.datasets, args.object)}}
    for key, counts in result["coverage"].items():
        print(key)
        for row, n in counts.items():
            print(f"  {row}: {n}")
    if args.hover:
        result["hover"] = hover_inputs(domain, args.datasets, args.hover, seeds, args.object)
        print(json.dumps(result["hover"], indent=1))
    if args.trace:
        result["trace"] = trace(domain, args.trace, seeds, args.object)
    if args.queue:
        result["queue"] = queue_arrivals(args.queue)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()

"""Where the motion planners' refinements fail: a run's problems refined from each start, with each execution noise,
side by side, and every failure's action, reason and end pose (docs/results.md#robosuite-learning).

Problems: ``--problems`` new ones (seeds from ``--seed-offset``), and with ``--queue CHECKPOINT`` as many of the
structured-rollout states that checkpoint's Q_task still held (origin ``rollout``, drawn without replacement). Each is
planned once by Fast Downward and refined by the TAMP expert from every start of ``--starts``: ``cold`` and, with
``--checkpoint``, ``policy`` (the checkpoint's motion policy rolled out, plus the deviation cost, as the motion planners
do under ``feedback=full``), each with every scale of ``--noise`` (train.extensions.execution_noise; drawn from the
problem's seed, so each start sees the same draws). A failed ``moveto``/``grasp`` post-condition is described by the
grip site's offset from the object's axis (m), its tilt from pointing down (rad) and the fingers' yaw off the object's
narrow side (rad), the clauses of ``ready``.

    python sweeps/planner_failures.py --experiment robosuite_2obj --problems 20 --checkpoint RUN/checkpoint.pt \\
      --noise 0 0.3 --out failures.json
"""

import argparse
import json
from collections import Counter

import numpy as np
import torch

from tamp_ocp.config import build_expert, load_config
from tamp_ocp.domains.robosuite.symbolic import finger_misalignment, index
from tamp_ocp.domains.tracking import ExecutionNoise
from tamp_ocp.runtime import load_checkpoint, motion_policy_from_checkpoint
from tamp_ocp.tamp import plan_task
from tamp_ocp.workers import policy_initializer


def end_pose(state, obj: str) -> dict:
    i = index(state, obj)
    return {"offset_m": float(np.linalg.norm(state.grip_pos[:2] - state.objects[i, :2])),
            "tilt_rad": float(np.arccos(np.clip(-state.grip_rot[2, 2], -1.0, 1.0))), "yaw_off_rad": finger_misalignment(state, obj)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--experiment", default="robosuite_2obj")
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--seed-offset", type=int, default=500000)
    parser.add_argument("--checkpoint", help="the motion policy of the 'policy' start")
    parser.add_argument("--queue", help="a checkpoint whose Q_task rollout states are refined as well")
    parser.add_argument("--starts", nargs="+", default=None, help="cold, policy (default: both where --checkpoint is given)")
    parser.add_argument("--noise", nargs="+", type=float, default=[0.3])
    parser.add_argument("--out", default="planner_failures.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = load_config([f"+experiment={args.experiment}"])
    domain, expert = build_expert(cfg)
    sim = domain.make_sim()
    starts = args.starts or (["cold", "policy"] if args.checkpoint else ["cold"])
    if "policy" in starts and not args.checkpoint:
        parser.error("--starts policy needs --checkpoint")
    initializers = {"cold": None}
    if args.checkpoint:
        motion = motion_policy_from_checkpoint(load_checkpoint(args.checkpoint))
        initializers["policy"] = policy_initializer(domain, sim, motion, cfg.train.deviation_weight)
    problems = [("new", s, domain.sample_problem(s)) for s in range(args.seed_offset, args.seed_offset + args.problems)]
    if args.queue:
        queued = [e[2] for e in load_checkpoint(args.queue)["q_task"] if e[2].origin == "rollout"]
        picks = np.random.default_rng(args.seed_offset).choice(len(queued), min(args.problems, len(queued)), replace=False)
        problems += [("rollout", args.seed_offset + int(k), queued[k].problem) for k in picks]
    rows = []
    for origin, seed, problem in problems:
        plan = plan_task(domain, expert.planner, sim, domain.reset(sim, problem), frozenset())
        for start in starts:
            for scale in args.noise:
                expert.initializer = initializers[start]
                expert.noise = ExecutionNoise(scale, len(domain.control_limits()), (domain.gripper_dof,), seed) if scale > 0 else None
                state = domain.reset(sim, problem)
                records = []
                ok, state, action, _ = expert.refine_plan(sim, state, plan, records, [])
                row = {"origin": origin, "seed": seed, "start": start, "noise": scale, "plan": [str(a) for a in plan], "ok": bool(ok),
                       "cold_fallbacks": sum(r.cold_fallback for r in records), "iterations": sum(r.iterations for r in records)}
                if not ok:
                    row.update(failed_action=str(action), status=records[-1].status, failed=records[-1].failed)
                    if action.name in ("moveto", "grasp"):
                        row.update(end_pose(state, action.args[0]))
                rows.append(row)
                print(json.dumps(row), flush=True)
    summary = {}
    for origin in dict.fromkeys(r["origin"] for r in rows):
        for start in starts:
            for scale in args.noise:
                group = [r for r in rows if (r["origin"], r["start"], r["noise"]) == (origin, start, scale)]
                failed = [r for r in group if not r["ok"]]
                key = f"{origin} {start} noise={scale}"
                summary[key] = {"problems": len(group), "failed": len(failed), "cold_fallbacks": sum(r["cold_fallbacks"] for r in group),
                                "by_action": dict(Counter(f"{r['failed_action'].split('(')[0]} {r['status']}" for r in failed))}
                print(f"{key}: {len(failed)} of {len(group)} failed {summary[key]['by_action']}")
    with open(args.out, "w") as f:
        json.dump({"experiment": args.experiment, "checkpoint": args.checkpoint, "queue": args.queue, "summary": summary, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()

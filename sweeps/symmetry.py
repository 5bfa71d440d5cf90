"""Whether a robosuite policy sees the objects only up to their symmetries: the checkpoint alone on held-out problems,
each problem once per yaw shift (every object's yaw turned by the same angle, rad), and how many problems' outcomes
change against the unshifted ones (docs/notes/learning_robosuite.md#the-objects-symmetry).

A half-turn (π) gives the same scene for the boxes (a box turned half a turn about its vertical axis is the same box,
and the expert grasps it the same way); a small shift (±0.01 rad) measures how often an outcome changes for a
scene that is nearly the same. A policy that sees the boxes only up to their symmetries changes about as many
outcomes under the half-turn as under the small shift.

    python sweeps/symmetry.py RUN/checkpoint.pt --experiment robosuite_2obj --problems 50 --shifts 0 3.141592653589793 0.01 --out symmetry.json
"""

import argparse
import dataclasses
import json

import torch

from tamp_ocp.config import build_domain, load_config
from tamp_ocp.runtime import evaluate, load_checkpoint, policy_from_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--experiment", default="robosuite_2obj")
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument("--seed-offset", type=int, default=1000000)
    parser.add_argument("--shifts", nargs="+", type=float, default=[0.0, 3.141592653589793, 0.01])
    parser.add_argument("--max-steps", type=int, help="control steps per episode (default: the experiment's eval.max_steps)")
    parser.add_argument("--out", default="symmetry.json")
    args = parser.parse_args()
    if args.shifts[0] != 0.0:
        parser.error("--shifts starts with 0: the outcomes every other shift is compared with")
    torch.set_num_threads(1)
    cfg = load_config([f"+experiment={args.experiment}"])
    domain = build_domain(cfg)
    policy = policy_from_checkpoint(load_checkpoint(args.checkpoint), switch_margin=cfg.eval.switch_margin, domain=domain)
    seeds = list(range(args.seed_offset, args.seed_offset + args.problems))
    outcomes = {}
    for shift in args.shifts:
        problems = [dataclasses.replace(p, yaws=p.yaws + shift) for p in map(domain.sample_problem, seeds)]
        failed = set(evaluate(domain, policy, problems, max_steps=args.max_steps or cfg.eval.max_steps)["failed"])
        outcomes[shift] = [i not in failed for i in range(len(seeds))]
    base = outcomes[0.0]
    rows = [{"shift_rad": s, "succeeded": sum(ok), "problems": len(ok), "changed_against_0": sum(a != b for a, b in zip(ok, base)),
             "succeeded_seeds": [seed for seed, o in zip(seeds, ok) if o]} for s, ok in outcomes.items()]
    for r in rows:
        print(f"shift {r['shift_rad']:+.4f} rad: {r['succeeded']} of {r['problems']} succeeded, {r['changed_against_0']} outcomes changed against 0")
    with open(args.out, "w") as f:
        json.dump({"checkpoint": args.checkpoint, "experiment": args.experiment, "seed_offset": args.seed_offset,
                   "max_steps": args.max_steps or cfg.eval.max_steps, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()

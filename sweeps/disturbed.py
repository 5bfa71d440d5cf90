"""Which objects a robosuite policy knocks: the checkpoint alone on given seeds (or on the failed seeds of an
``eval.json``), and per episode, for each object, the first control step at which it had moved more than 1 cm or
tilted more than 5° from where it started, before it was first held and while the task action was about another
object; the task action then, and the grip site's horizontal distance from the object's axis and height above its
top at that step (docs/notes/learning_robosuite.md#the-carried-milk-knocks-the-cereal-over).

    python sweeps/disturbed.py models/robosuite_2obj.pt --from-eval RUN/eval/eval.json --out disturbed.json
    python sweeps/disturbed.py RUN/checkpoint.pt --seeds 1000002 1000035
"""

import argparse
import json

import numpy as np
import torch

from tamp_ocp.config import build_domain, load_config
from tamp_ocp.domains.robosuite.symbolic import holding, top
from tamp_ocp.envs import DomainEnv
from tamp_ocp.runtime import load_checkpoint, policy_from_checkpoint

MOVED_M, TILTED_DEG = 0.01, 5.0


def displacement(s, i: int, start: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    """(m, deg) how far object i's centre has moved, and its vertical axis tilted, from ``start`` = (centre, axis)."""
    p0, z0 = start
    return float(np.linalg.norm(s.objects[i, :3] - p0)), float(np.degrees(np.arccos(np.clip(s.object_rot(i)[:, 2] @ z0, -1, 1))))


def episode(env, policy, domain, max_steps: int) -> dict:
    """One episode of ``policy`` on ``env``'s next problem: its outcome, and each object's first disturbance or None."""
    td = env.reset()
    s = env.state
    start = {o: (s.objects[i, :3].copy(), s.object_rot(i)[:, 2].copy()) for i, o in enumerate(s.names)}
    first, held, success, steps = dict.fromkeys(s.names), set(), False, 0
    with torch.no_grad():
        for steps in range(1, max_steps + 1):
            td = env.step(policy(td))
            action = str(domain.ground_action({k: td["plan", k].view(-1)[0] for k in ("action", "object")}))
            s = env.state
            held |= {o for o in s.names if holding(s, o)}
            for i, o in enumerate(s.names):
                if first[o] is not None or o in held or action.endswith(f"({o})"):  # moved on purpose, or being grasped
                    continue
                moved, tilt = displacement(s, i, start[o])
                if moved > MOVED_M or tilt > TILTED_DEG:
                    first[o] = {"step": steps, "action": action, "grip_from_axis_m": float(np.linalg.norm(s.grip_pos[:2] - s.objects[i, :2])),
                                "grip_above_top_m": float(s.grip_pos[2] - top(s, o))}
            nxt = td["next"]
            if bool(nxt["done"]):
                success = bool(nxt["terminated"])
                break
            td = nxt
    ends = {o: dict(zip(("moved_m", "tilted_deg"), displacement(s, i, start[o]))) for i, o in enumerate(s.names)}
    return {"seed": env.problem.seed, "success": success, "steps": steps, "first_disturbed": first, "at_the_end": ends}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--experiment", default="robosuite_2obj")
    seeds = parser.add_mutually_exclusive_group(required=True)
    seeds.add_argument("--seeds", nargs="+", type=int)
    seeds.add_argument("--from-eval", help="an eval.json of mode=eval: its failed seeds")
    parser.add_argument("--max-steps", type=int, help="control steps per episode (default: the experiment's eval.max_steps)")
    parser.add_argument("--out", default="disturbed.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = load_config([f"+experiment={args.experiment}"])
    domain = build_domain(cfg)
    if domain.name != "robosuite":
        parser.error(f"--experiment {args.experiment} is a {domain.name} experiment; this reads robosuite's objects")
    policy = policy_from_checkpoint(load_checkpoint(args.checkpoint), switch_margin=cfg.eval.switch_margin, domain=domain)
    chosen = args.seeds if args.seeds else json.load(open(args.from_eval))["failed_seeds"]
    max_steps = args.max_steps or cfg.eval.max_steps
    env = DomainEnv(domain, max_steps=max_steps, problems=[domain.sample_problem(s) for s in chosen])
    rows = []
    for _ in chosen:
        rows.append(episode(env, policy, domain, max_steps))
        r = rows[-1]
        hits = ", ".join(f"{o} at step {d['step']} during {d['action']} ({d['grip_from_axis_m']:.3f} m from its axis, "
                         f"{d['grip_above_top_m']:.3f} m above its top)" for o, d in r["first_disturbed"].items() if d)
        print(f"seed {r['seed']}: {'success' if r['success'] else 'failure'} after {r['steps']} steps; disturbed: {hits or 'none'}", flush=True)
    knocked = sum(any(d for d in r["first_disturbed"].values()) for r in rows)
    print(f"{knocked} of {len(rows)} episodes disturbed an object it did not hold")
    with open(args.out, "w") as f:
        json.dump({"checkpoint": args.checkpoint, "experiment": args.experiment, "max_steps": max_steps, "episodes": rows}, f, indent=1)


if __name__ == "__main__":
    main()

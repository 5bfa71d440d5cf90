"""The trained policy alone (no planner) on held-out problems, through the TorchRL env."""

from __future__ import annotations

import numpy as np
import torch

from tamp_ocp.envs import Pick2DEnv
from tamp_ocp.policy import FlatPolicyNet, MotionPolicyNet, PolicySpec, TaskPolicyNet, flat_policy, hierarchical_policy


def policy_from_checkpoint(state: dict):
    spec = PolicySpec(**state["spec"])
    tr = state["trainers"]
    if state["policy"] == "hierarchical":
        task, motion = TaskPolicyNet(spec), MotionPolicyNet(spec, separate=any(k.startswith("nets.1") for k in tr["motion"]["net"]))
        task.load_state_dict(tr["task"]["net"])
        motion.load_state_dict(tr["motion"]["net"])
        return hierarchical_policy(spec, task, motion)
    flat = FlatPolicyNet(spec)
    flat.load_state_dict(tr["flat"]["net"])
    return flat_policy(flat)


def motion_policy_from_checkpoint(state: dict):
    """Callable (obs (B, d), labels) → controls, for the motion planner's policy rollouts."""
    from tamp_ocp.policy import AffineSelection

    spec = PolicySpec(**state["spec"])
    weights = state["trainers"]["motion"]["net"]
    net = MotionPolicyNet(spec, separate=any(k.startswith("nets.1") for k in weights))
    net.load_state_dict(weights)
    stage1 = AffineSelection(spec)
    return lambda obs, labels: net(obs, labels["action"], stage1(obs, labels))


def evaluate(domain, policy, problems, max_steps: int = 300) -> dict:
    env = Pick2DEnv(domain, max_steps=max_steps, problems=problems)
    successes, distances, steps = [], [], []
    with torch.no_grad():
        for _ in problems:
            td = env.rollout(max_steps, policy=policy, break_when_any_done=True)
            successes.append(bool(td["next", "terminated"][-1].item()))
            s = env.state
            distances.append(float(np.linalg.norm(s.objects - s.targets[s.goal], axis=1).mean()))
            steps.append(int(td.shape[0]))
    return {"success_rate": float(np.mean(successes)), "mean_object_target_distance": float(np.mean(distances)),
            "mean_steps": float(np.mean(steps)), "problems": len(problems), "max_steps": max_steps}

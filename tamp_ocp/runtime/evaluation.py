"""The trained policy alone (no planner) on held-out problems, through the TorchRL env."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from torchrl.envs import TransformedEnv
from torchrl.modules.utils import get_primers_from_module

from tamp_ocp.envs import DomainEnv
from tamp_ocp.errors import CheckpointMismatch
from tamp_ocp.policy import PolicySpec, flat_policy, hierarchical_policy, motion_controls, net_from_weights, spec_differences
from tamp_ocp.workers import published_weights


def check_checkpoint_domain(state: dict, domain) -> None:
    """Raise :class:`~tamp_ocp.errors.CheckpointMismatch` naming the fields where the checkpoint's policy spec is not the
    one ``domain`` builds: its networks would read other inputs (another object count, or an observation layout of
    older code)."""
    differ = spec_differences(state["spec"], domain.policy_spec())
    if differ:
        raise CheckpointMismatch(f"the checkpoint's policy was trained on other inputs than this domain gives ({', '.join(differ)} differ): "
                                 "another domain or object count, or the observation of older code")


def policy_from_checkpoint(state: dict, switch_margin: float = 0.0, domain=None):
    """The checkpoint's published policy; ``switch_margin`` (nats) gives a hierarchical one the hysteresis of
    :class:`~tamp_ocp.policy.CommittedChoose` (the flat policy has no choice to hold). With ``domain``, first
    :func:`check_checkpoint_domain`."""
    if domain is not None:
        check_checkpoint_domain(state, domain)
    spec = PolicySpec.from_saved(state["spec"])
    tr = state["trainers"]
    if state["policy"] == "hierarchical":
        return hierarchical_policy(spec, net_from_weights(spec, "task", published_weights(tr["task"])),
                                   net_from_weights(spec, "motion", published_weights(tr["motion"])), switch_margin=switch_margin)
    if state["policy"] == "ppo":  # the Gaussian's mean (TorchRL's deterministic interaction type, its default)
        from tamp_ocp.policy.ppo import ppo_actor_from_weights

        return ppo_actor_from_weights(spec, published_weights(tr["ppo"]))
    return flat_policy(net_from_weights(spec, "flat", published_weights(tr["flat"])))


def motion_policy_from_checkpoint(state: dict, domain=None):
    """Callable (obs (B, d), labels) → controls, for the motion planner's policy rollouts (with ``domain``, first
    :func:`check_checkpoint_domain`)."""
    if domain is not None:
        check_checkpoint_domain(state, domain)
    spec = PolicySpec.from_saved(state["spec"])
    return motion_controls(spec, net_from_weights(spec, "motion", published_weights(state["trainers"]["motion"])))


@contextlib.contextmanager
def one_torch_thread():
    """torch on one intra-op thread inside, the previous count restored after. At batch 1 more threads only
    contend: an ensemble's batched matmul (:class:`~tamp_ocp.policy.networks.EnsembleLinear`) split over this
    machine's two threads took 24 ms a layer beside another run, against 0.06 ms on one."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def save_rollout(path, domain, td, problem, success: bool) -> None:
    """One episode as ``rollout_<seed>.npz`` (:func:`~tamp_ocp.workers.labels.write_rollout_file`): the domain's flat
    state at every step (each rebuilds its problem exactly: ``domain.problem_from_configuration``)."""
    from tamp_ocp.workers.labels import write_rollout_file

    configurations = torch.cat([td["configuration"], td["next", "configuration"][-1:]]).numpy()
    write_rollout_file(path, domain, configurations, td["goal"][0].numpy(), success, problem.seed, actions=td["action"].numpy())


def evaluate(domain, policy, problems, max_steps: int = 300, progress: bool = True, record: int = 0, record_dir=None) -> dict:
    """Success rate, mean remaining object–target distance (m), mean steps, the indices of the problems
    that failed (``failed``), how many non-finite actions were refused (``refused_steps``) and on how many steps the
    simulator diverged (``unstable_steps``; each ended its episode: :class:`~tamp_ocp.envs.DomainEnv`), over one
    episode per problem. Where the domain measures it
    (``domain.pushed_distance``), also how far objects were shoved with open fingers (m; ``pushed_distance``: one
    per problem), the mean over failures and successes, and how many episodes pushed more than 0.5 m; likewise
    (``unheld_distance``) every object's travel while it was not held, closed-finger drags included.

    Runs on one torch thread (:func:`one_torch_thread`), as the workers do; ``progress`` shows a bar with the
    successes so far. The first ``record`` episodes are saved in ``record_dir`` (:func:`save_rollout`)."""
    base_env = DomainEnv(domain, max_steps=max_steps, problems=problems)
    primer = get_primers_from_module(policy, warn=False)  # the state a policy carries between steps, if any
    env = TransformedEnv(base_env, primer) if primer is not None else base_env
    successes, distances, steps, pushed, unheld = [], [], [], [], []
    cols = [TextColumn("[bold]eval"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"), TimeElapsedColumn()]
    with torch.no_grad(), one_torch_thread(), Progress(*cols, disable=not progress) as bar:
        task = bar.add_task("", total=len(problems))
        for i, problem in enumerate(problems):
            td = env.rollout(max_steps, policy=policy, break_when_any_done=True)
            successes.append(bool(td["next", "terminated"][-1].item()))
            if i < record:
                save_rollout(Path(record_dir) / f"rollout_{problem.seed if problem.seed is not None else i}.npz", domain, td, problem, successes[-1])
            bar.update(task, advance=1, description=f"{sum(successes)} succeeded")
            distances.append(float(np.mean(domain.goal_distances(base_env.state))))
            steps.append(int(td.shape[0]))
            if hasattr(domain, "pushed_distance"):
                configurations = torch.cat([td["configuration"], td["next", "configuration"][-1:]]).numpy()
                pushed.append(domain.pushed_distance(configurations))
                unheld.append(domain.unheld_distance(configurations))
    result = {"success_rate": float(np.mean(successes)), "mean_object_target_distance": float(np.mean(distances)),
              "mean_steps": float(np.mean(steps)), "problems": len(problems), "max_steps": max_steps,
              "failed": [i for i, ok in enumerate(successes) if not ok], "refused_steps": base_env.refused_steps,
              "unstable_steps": base_env.unstable_steps}
    if pushed:
        ok, p = np.array(successes), np.array(pushed)
        result.update({"pushed_distance": pushed, "pushed_over_0.5m": {"failed": int((p[~ok] > 0.5).sum()), "succeeded": int((p[ok] > 0.5).sum())},
                       "mean_pushed_distance": {"failed": float(p[~ok].mean()) if (~ok).any() else None,
                                                "succeeded": float(p[ok].mean()) if ok.any() else None}})
        u = np.array(unheld)
        result.update({"unheld_distance": unheld, "unheld_over_0.5m": {"failed": int((u[~ok] > 0.5).sum()), "succeeded": int((u[ok] > 0.5).sum())}})
    return result


def evaluate_held_out(domain, policy, seed_offset: int, n_problems: int, max_steps: int = 300, record: int = 0, record_dir=None) -> dict:
    """:func:`evaluate` on the problems of seeds ``seed_offset`` … ``seed_offset + n_problems − 1``, with the seeds
    of the failures (``failed_seeds``, to replay one) in place of their indices, and ``seed_offset``."""
    seeds = [int(seed_offset) + i for i in range(n_problems)]
    result = evaluate(domain, policy, [domain.sample_problem(s) for s in seeds], max_steps=max_steps, record=record, record_dir=record_dir)
    result["failed_seeds"] = [seeds[i] for i in result.pop("failed")]
    result["seed_offset"] = int(seed_offset)
    return result


def evaluate_snapshots(domain, run_dir, seed_offset: int, n_problems: int, max_steps: int = 300) -> dict:
    """Each snapshot of the run in ``run_dir`` (``snapshots/*.pt``) and its final ``checkpoint.pt``, in training order,
    alone on the same held-out problems (:func:`evaluate_held_out`): ``{"points": [{checkpoint, iteration, elapsed_s,
    success, mean_object_target_distance}, ...]}``, what ``RUN/progress.json`` holds."""
    from tamp_ocp.runtime.checkpoints import load_checkpoint

    run_dir = Path(run_dir)
    points = []
    for path in [*sorted((run_dir / "snapshots").glob("*.pt")), run_dir / "checkpoint.pt"]:
        state = load_checkpoint(path)
        result = evaluate_held_out(domain, policy_from_checkpoint(state, domain=domain), seed_offset, n_problems, max_steps=max_steps)
        points.append({"checkpoint": str(path.relative_to(run_dir)), "iteration": state.get("iteration"), "elapsed_s": state.get("elapsed_s"),
                       "success": result["success_rate"], "mean_object_target_distance": result["mean_object_target_distance"]})
    return {"seed_offset": int(seed_offset), "problems": int(n_problems), "points": points}

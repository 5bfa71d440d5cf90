"""What a TAMP run writes: ``result.json`` (summary) and ``trajectory.npz`` (executed trajectory)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tamp_ocp.io import write_json, write_npz
from tamp_ocp.tamp.expert import TampResult


def result_summary(result: TampResult, domain, problem) -> dict:
    state = result.final_state
    return {
        "success": bool(result.success),
        "status": result.status,
        "message": result.message,
        "domain": domain.name,
        "n_objects": domain.n_objects,
        "seed": problem.seed,
        "plan": result.plan,
        "replans": result.replans,
        "actions": [{"action": a.action, "solve_time_s": a.solve_time_s, "iterations": a.iterations, "horizon": a.horizon,
                     "status": a.status, "failed": a.failed} for a in result.actions],
        "time_to_first_action_s": result.time_to_first_action_s,
        "total_time_s": result.total_time_s,
        "planning_time_s": result.planning_time_s,
        **domain.state_summary(state),
    }


def write_run(out_dir: str | Path, result: TampResult, domain, problem) -> dict:
    out_dir = Path(out_dir)
    summary = result_summary(result, domain, problem)
    write_json(out_dir / "result.json", summary)
    obs, us, labels = result.samples()
    scene, step_action = result.scene()
    knots, guesses = padded_knots(result)
    iterates, iterate_stats = padded_iterates(result)
    states, commands = result.episode()
    write_npz(out_dir / "trajectory.npz", configurations=result.trajectory, observations=obs, controls=us,
              actions=np.array(labels, dtype=str), dt=np.array(domain.control_dt), scene=scene, step_action=step_action,
              knots=knots, guesses=guesses, iterates=iterates, iterate_stats=iterate_stats, states=states, commands=commands,
              goal=np.asarray(domain.goal(result.final_state) if result.final_state is not None else []))
    return summary


def padded_iterates(result: TampResult) -> tuple[np.ndarray, np.ndarray]:
    """(iterates (A, I_max, H_max + 1, nq), their (cost, violation, accepted) (A, I_max, 3)), NaN-padded: every SQP or
    IPOPT iterate of every action's OCP where the expert recorded them (``record_iterates``), else I_max = 0."""
    nq = result.trajectory.shape[1]
    kept = [a.iterates for a in result.actions]
    n_it = max([len(x) for x, _ in kept if x is not None] + [0])
    rows = max([x.shape[1] for x, _ in kept if x is not None and len(x)] + [1])
    xs, stats = np.full((len(kept), n_it, rows, nq), np.nan), np.full((len(kept), n_it, 3), np.nan)
    for i, (x, st) in enumerate(kept):
        if x is not None and len(x):
            xs[i, : len(x), : x.shape[1]] = x[..., :nq]
            stats[i, : len(st)] = st
    return xs, stats


def padded_knots(result: TampResult) -> tuple[np.ndarray, np.ndarray]:
    """(knots, guesses), each (A, H_max + 1, nq) with NaN past an action's own horizon: the OCP solution (or last
    iterate) and the initial guess of every action in ``result.actions``, in its order."""
    nq = result.trajectory.shape[1]
    rows = max([len(a.knots) for a in result.actions if a.knots is not None] + [1])
    knots, guesses = (np.full((len(result.actions), rows, nq), np.nan) for _ in range(2))
    for i, a in enumerate(result.actions):
        for out, xs in ((knots, a.knots), (guesses, a.guess)):
            if xs is not None:
                out[i, : len(xs)] = np.asarray(xs)[:, :nq]
    return knots, guesses


def one_line(summary: dict) -> str:
    first = summary["time_to_first_action_s"]
    return (f"{'SUCCESS' if summary['success'] else 'FAILED'} [{summary['status']}] {summary['domain']} "
            f"n_objects={summary['n_objects']} seed={summary['seed']} actions={len(summary['plan'])} replans={summary['replans']} "
            f"first_action={first if first is None else round(first, 2)}s total={summary['total_time_s']:.2f}s")

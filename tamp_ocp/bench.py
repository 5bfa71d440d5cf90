"""Benchmarks that write JSON (never timed tests).

    python -m tamp_ocp.bench tamp --domain pick2d --objects 1 2 5 --problems 20 --out bench_tamp.json
    python -m tamp_ocp.bench ocp  --domain pick2d --objects 2 --problems 5 --out bench_ocp.json

``tamp``: success rate (judged by the domain's success test on the simulator state after execution), median
and 90th-percentile time to first action and total time, per object count. Problem seeds start at
``--seed-offset`` (default 100000, away from the seeds training uses).

``accel``: on the same problems, refinement time per supervised step with the OCP initialised from the motion
policy of each ``--checkpoints`` file (rollout + deviation cost) vs cold, side by side (report: ~2×); ``--variants``
picks among ``policy`` and, on robosuite, ``policy_simulator`` (the rollout stepped in MuJoCo) beside ``cold``.

``progress``: the policy alone of each ``--checkpoints`` file on ``--problems`` problems (seeds from ``--seed-offset``,
e.g. 1000000 for the held-out ones): per episode the task actions it chose and every symbolic atom that ever held,
and over the episodes how many reached each atom: where a policy that never succeeds stops.

``policy``: hierarchical policy step latency at batch 1 on the CPU.

``learn``: the learning loop for ``--minutes`` of wall time (config ``conf/`` with ``--set`` overrides, e.g.
``feedback=none policy=flat``), then the policy alone on ``--problems`` held-out problems (seeds from
``eval.seed_offset``), once per ``--objects`` count; the run directories stay under ``--run-dir``.

``refit``: a run's task net (``--net task``) or motion net (``--net motion``) refitted offline: for each ``--lrs``
rate, a fresh net (``--hidden`` widths, else the run's) trained for ``--steps`` on the run's saved D_task and D_neg
(its ``task_mix``, ``negative_weight`` and batch size), or D_motion, then the policy alone, with the run's own other
net, on ``--problems`` of the run's held-out problems: what the net's training makes of the data the run gathered,
without gathering it again. ``--save DIR`` also writes each refitted policy as ``DIR/refit_<net>_lr<lr>.pt``, a
checkpoint ``mode=eval`` reads. ``--set KEY=VALUE`` changes dotted keys of the run's config for the refit, where
they change only what the refitted net reads (e.g. ``policy.separate_motion_nets=true`` for one stage-2 net per
action); one that changes what the run's other net reads is refused (that net is kept as the run trained it).
``--ema DECAY`` also keeps a moving average of the weights during each fit and evaluates it beside the last
iterate, on the same problems (``eval_averaged``; the saved policy is then the average).

``soak``: ``run.py mode=train runtime=ray`` (with ``--set`` overrides, e.g. ``+experiment=robosuite_2obj``) for ``--minutes``,
and every ``--sample-s`` seconds each process of its tree (driver, Ray's GCS and raylet, one worker per actor): resident
memory and open file descriptors, beside the run's last ``metrics.csv`` row (queue lengths, dataset sizes). The JSON
is rewritten after every sample (a stopped soak keeps what it measured) and gives each process's growth per hour (a
least-squares slope over the samples after ``--warmup-min``); ``--plot`` draws memory, descriptors and queues (PNG + SVG).

``ocp``: the OCPs met while solving the problems, each solved cold (the domain's initial guess) and
warm-started from its solution perturbed by ``--noise`` (m, rad), side by side in one run: iterations, outer
iterates (the solver callbacks' count: SQP steps, IPOPT convexifications) and the wall-time ratio cold / warm.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from rich.progress import Progress

from tamp_ocp.domains import make_domain
from tamp_ocp.errors import CheckpointMismatch, ConfigError, OcpInfeasible
from tamp_ocp.io import write_json
from tamp_ocp.ocp import RecordIterates, solve
from tamp_ocp.schema import EvalConfig, TrainConfig
from tamp_ocp.tamp import TampExpert, solver_options
from tamp_ocp.task import make_planner


def _pct(values, q):
    return float(np.percentile(values, q)) if values else None


def bench_tamp(args) -> dict:
    out = {"benchmark": "tamp", "domain": args.domain, "solver": args.solver, "problems": args.problems,
           "seed_offset": args.seed_offset, "machine": platform.processor() or platform.machine(), "by_objects": {}}
    with Progress() as progress:
        for n in args.objects:
            domain = make_domain(args.domain, n_objects=n)
            expert = TampExpert(domain, make_planner("fast_downward", timeout_s=args.planner_timeout), solver=args.solver,
                                solver_options=solver_options(domain, args.solver))
            sim = domain.make_sim()
            rows = []
            task = progress.add_task(f"{args.domain} {n} objects", total=args.problems)
            for i in range(args.problems):
                seed = args.seed_offset + i
                r = expert.solve(sim, domain.sample_problem(seed))
                rows.append({"seed": seed, "success": r.success, "status": r.status, "replans": r.replans,
                             "time_to_first_action_s": r.time_to_first_action_s, "total_time_s": r.total_time_s,
                             "planning_time_s": r.planning_time_s, "n_actions": len(r.actions), "message": r.message})
                ok = sum(x["success"] for x in rows)
                progress.update(task, advance=1, description=f"{args.domain} {n} objects: {ok}/{len(rows)} ok")
            first = [x["time_to_first_action_s"] for x in rows if x["time_to_first_action_s"] is not None]
            total = [x["total_time_s"] for x in rows]
            out["by_objects"][str(n)] = {
                "success_rate": sum(x["success"] for x in rows) / len(rows),
                "time_to_first_action_s": {"median": _pct(first, 50), "p90": _pct(first, 90)},
                "total_time_s": {"median": _pct(total, 50), "p90": _pct(total, 90)},
                "problems": rows,
            }
            write_json(args.out or "bench_tamp.json", {**out, "partial": True})  # a long run keeps what it finished
    return out


def bench_ocp(args) -> dict:
    """Collect (action, state) pairs by running the expert, then solve each OCP cold and warm side by side."""
    rng = np.random.default_rng(0)
    pairs = []
    rows = []
    for n in args.objects:
        domain = make_domain(args.domain, n_objects=n)
        expert = TampExpert(domain, make_planner("fast_downward", timeout_s=args.planner_timeout), solver=args.solver,
                            solver_options=solver_options(domain, args.solver), record=False)
        sim = domain.make_sim()
        seen = []
        original = domain.build_ocp

        def recording(action, state, _orig=original, _seen=seen):
            _seen.append((action, state))
            return _orig(action, state)

        domain.build_ocp = recording  # record every OCP the expert builds
        for i in range(args.problems):
            expert.solve(sim, domain.sample_problem(args.seed_offset + i))
        domain.build_ocp = original
        pairs += [(domain, a, s) for a, s in seen]
    with Progress() as progress:
        task = progress.add_task("cold vs warm", total=len(pairs))
        for k, (domain, action, state) in enumerate(pairs):
            prob, cold_init = domain.build_ocp(action, state)
            try:
                ref = solve(prob, init=cold_init, solver=args.solver, options=solver_options(domain, args.solver))
            except OcpInfeasible:
                progress.update(task, advance=1)
                continue
            noise = rng.normal(scale=args.noise, size=ref.xs.shape)
            noise[0] = 0.0
            warm_init = ref.xs + noise
            order = ("cold", "warm") if k % 2 == 0 else ("warm", "cold")  # alternate to cancel drift
            res = {}
            for which in order:
                record = RecordIterates()
                try:
                    s = solve(prob, init=cold_init if which == "cold" else warm_init, solver=args.solver, options=solver_options(domain, args.solver),
                              callbacks=[record])
                    res[which] = (s.time, s.iterations, True, len(record.iterates))
                except OcpInfeasible as e:
                    res[which] = (e.solution.time if e.solution else np.nan, e.solution.iterations if e.solution else 0, False, len(record.iterates))
            rows.append({"action": str(action), "horizon": prob.horizon, "cold_time_s": res["cold"][0], "warm_time_s": res["warm"][0],
                         "cold_iterations": res["cold"][1], "warm_iterations": res["warm"][1],
                         "cold_iterates": res["cold"][3], "warm_iterates": res["warm"][3],
                         "cold_ok": res["cold"][2], "warm_ok": res["warm"][2]})
            progress.update(task, advance=1)
    both = [r for r in rows if r["cold_ok"] and r["warm_ok"]]
    return {
        "benchmark": "ocp", "domain": args.domain, "solver": args.solver, "noise": args.noise, "n_ocps": len(rows),
        "cold_success_rate": float(np.mean([r["cold_ok"] for r in rows])) if rows else None,
        "warm_success_rate": float(np.mean([r["warm_ok"] for r in rows])) if rows else None,
        "median_cold_iterations": statistics.median([r["cold_iterations"] for r in both]) if both else None,
        "median_warm_iterations": statistics.median([r["warm_iterations"] for r in both]) if both else None,
        "total_cold_time_s": float(sum(r["cold_time_s"] for r in both)),
        "total_warm_time_s": float(sum(r["warm_time_s"] for r in both)),
        "time_ratio_cold_over_warm": float(sum(r["cold_time_s"] for r in both) / max(sum(r["warm_time_s"] for r in both), 1e-12)) if both else None,
        "ocps": rows,
    }


def bench_accel(args) -> dict:
    """Refinement time per supervised step on the same problems, cold vs initialised from the motion policy of
    each checkpoint (rollout + deviation cost; the rollout's own time is counted), side by side in one run, for each
    of ``args.variants`` (default: all the domain has; ``cold`` always): ``cold``; ``policy`` (rolled out on the domain's
    model); on a domain with a ``policy_rollout`` option (robosuite), ``policy_simulator`` (rolled out in the simulator)."""
    import dataclasses

    import torch

    from tamp_ocp.runtime import load_checkpoint, motion_policy_from_checkpoint
    from tamp_ocp.runtime.evaluation import check_checkpoint_domain
    from tamp_ocp.workers import initialize_from_policy

    torch.set_num_threads(1)  # as the motion planners do: on two threads an ensemble's batch-1 rollout cost 13 ms a step
    points = []
    for path in args.checkpoints:
        state = load_checkpoint(path)
        motion_policy = motion_policy_from_checkpoint(state)
        for n in args.objects:
            domain = make_domain(args.domain, n_objects=n)
            check_checkpoint_domain(state, domain)
            sim = domain.make_sim()
            planner = make_planner("fast_downward", timeout_s=args.planner_timeout)
            timer = {"init": 0.0}

            def initializer(rollout_domain):
                def init(action, state_, problem, cold):
                    t0 = time.perf_counter()
                    out = initialize_from_policy(rollout_domain, sim, motion_policy, action, problem, cold, args.deviation_weight)
                    timer["init"] += time.perf_counter() - t0
                    return out
                return init

            options = solver_options(domain, args.solver)
            starts = {"cold": lambda: None, "policy": lambda: initializer(domain)}
            if "policy_rollout" in {f.name for f in dataclasses.fields(domain)}:
                starts["policy_simulator"] = lambda: initializer(make_domain(args.domain, n_objects=n, policy_rollout="simulator"))
            chosen = ["cold"] + [v for v in (args.variants or starts) if v != "cold"]  # cold: what every ratio divides
            unknown = sorted(set(chosen) - set(starts))
            if unknown:
                raise ConfigError("--variants", unknown, sorted(starts), hint=f"domain {args.domain} has the starts {', '.join(starts)}")
            variants = {label: starts[label]() for label in chosen}
            rows = []
            for i in range(args.problems):
                seed = args.seed_offset + i
                row = {"seed": seed}
                labels = list(variants)
                for label in labels[i % len(labels):] + labels[:i % len(labels)]:  # each variant first as often
                    timer["init"] = 0.0
                    r = TampExpert(domain, planner, solver=args.solver, solver_options=options,
                                   initializer=variants[label]).solve(sim, domain.sample_problem(seed))
                    steps = sum(len(a.observations) for a in r.actions if a.success and a.observations is not None)
                    solve_s = sum(a.solve_time_s for a in r.actions)
                    row[label] = {"success": r.success, "refine_time_s": solve_s + timer["init"], "solve_time_s": solve_s,
                                  "policy_rollout_s": timer["init"], "supervised_steps": steps,
                                  "iterations": sum(a.iterations for a in r.actions),
                                  "cold_fallbacks": sum(a.cold_fallback for a in r.actions)}  # policy starts that failed
                rows.append(row)

            def per_step(label, key="refine_time_s"):
                return sum(r[label][key] for r in rows) / max(sum(r[label]["supervised_steps"] for r in rows), 1)

            point = {"checkpoint": str(path), "iteration": state.get("iteration"), "elapsed_s": state.get("elapsed_s"), "n_objects": n,
                     "problems": rows}
            for label in variants:
                point[f"{label}_s_per_step"] = per_step(label)
                point[f"{label}_success"] = float(np.mean([r[label]["success"] for r in rows]))
                point[f"median_{label}_iterations"] = statistics.median([r[label]["iterations"] for r in rows])
                point[f"{label}_cold_fallbacks"] = sum(r[label]["cold_fallbacks"] for r in rows)
                if label != "cold":
                    point[f"ratio_cold_over_{label}"] = per_step("cold") / per_step(label) if per_step(label) > 0 else None
                    point[f"{label}_solve_only_s_per_step"] = per_step(label, "solve_time_s")  # without the rollout's own time
            points.append(point)
            print(f"{path}: it {state.get('iteration')}: " + ", ".join(f"{label} {point[f'{label}_s_per_step'] * 1e3:.1f} ms/step" for label in variants))
    return {"benchmark": "accel", "domain": args.domain, "solver": args.solver, "deviation_weight": args.deviation_weight, "points": points}


def bench_progress(args) -> dict:
    """How far the policy alone gets: per held-out episode of each checkpoint, the task actions it chose
    (run-length: [action, steps]) and every symbolic atom that held at some step; and over the episodes, how many
    reached each atom. Where success is 0 this says which action's post-conditions the policy never reaches."""
    import itertools

    import torch

    from tamp_ocp.envs import DomainEnv
    from tamp_ocp.runtime import load_checkpoint, policy_from_checkpoint
    from tamp_ocp.runtime.evaluation import check_checkpoint_domain

    torch.set_num_threads(1)
    points = []
    for path in args.checkpoints:
        state = load_checkpoint(path)
        policy = policy_from_checkpoint(state)
        for n in args.objects:
            domain = make_domain(args.domain, n_objects=n)
            check_checkpoint_domain(state, domain)
            problems = [domain.sample_problem(args.seed_offset + i) for i in range(args.problems)]
            env = DomainEnv(domain, max_steps=args.max_steps, problems=problems)
            episodes = []
            with torch.no_grad():
                for problem in problems:
                    td = env.rollout(args.max_steps, policy, break_when_any_done=True)
                    chosen = td["plan", "action"].view(-1).tolist()
                    held = td["next", "symbolic"].any(0).tolist()
                    episodes.append({"seed": problem.seed, "success": bool(td["next", "terminated"][-1]), "steps": td.shape[0],
                                     "actions": [[domain.ACTIONS[a], len(list(g))] for a, g in itertools.groupby(chosen)],
                                     "reached": [str(a) for a, h in zip(env.atoms, held) if h]})
            reached = {str(a): sum(str(a) in e["reached"] for e in episodes) for a in env.atoms}
            points.append({"checkpoint": str(path), "iteration": state.get("iteration"), "elapsed_s": state.get("elapsed_s"), "n_objects": n,
                           "success": float(np.mean([e["success"] for e in episodes])), "reached": reached, "episodes": episodes})
            print(f"{path}: it {state.get('iteration')}: success {points[-1]['success']:.0%}; reached " +
                  ", ".join(f"{a} {k}" for a, k in reached.items() if k))
    return {"benchmark": "progress", "domain": args.domain, "seed_offset": args.seed_offset, "points": points}


def bench_learn(args) -> dict:
    """Train for a fixed wall budget, then evaluate the checkpoint alone on held-out problems (one JSON)."""
    from pathlib import Path

    from tamp_ocp.config import build_expert, build_runtime, load_config
    from tamp_ocp.runtime import CHECKPOINT, evaluate_held_out, load_checkpoint, policy_from_checkpoint

    runs = []
    for n in args.objects:
        overrides = [f"domain={args.domain}", f"domain.n_objects={n}", "mode=train", *args.set]
        cfg = load_config(overrides)
        run_dir = Path(args.run_dir or "out/bench_learn") / f"{args.domain}_{n}obj"
        domain, expert = build_expert(cfg)
        runtime = build_runtime(cfg, domain, expert, run_dir)
        t0 = time.perf_counter()
        final = runtime.run(budget_s=60.0 * args.minutes, max_iterations=args.iterations)
        train_s = time.perf_counter() - t0
        runtime.shutdown()
        policy = policy_from_checkpoint(load_checkpoint(run_dir / CHECKPOINT), switch_margin=cfg.eval.switch_margin)
        result = evaluate_held_out(domain, policy, cfg.eval.seed_offset, args.problems, max_steps=cfg.eval.max_steps)
        runs.append({"n_objects": n, "overrides": overrides, "run_dir": str(run_dir), "train_wall_s": train_s, "train": final, "eval": result})
        print(f"{n} objects ({' '.join(args.set) or 'defaults'}): success {result['success_rate']:.1%} on {args.problems} held-out problems "
              f"after {train_s / 60:.1f} min, {final.get('iteration')} iterations")
    return {"benchmark": "learn", "domain": args.domain, "minutes": args.minutes, "runs": runs}


def bench_refit(args) -> dict:
    """Fresh nets of kind ``--net`` trained offline on a run's saved datasets at each ``--lrs`` rate, each evaluated
    with the run's other net on the run's held-out problems (one JSON)."""
    import dataclasses
    from pathlib import Path

    import torch
    from omegaconf import OmegaConf

    from tamp_ocp.config import build_domain, load_config
    from tamp_ocp.policy import PolicySpec, hierarchical_policy, net_from_weights
    from tamp_ocp.runtime import CHECKPOINT, evaluate_held_out, load_checkpoint
    from tamp_ocp.runtime.inline import check_resumable, make_datasets, write_policy_file
    from tamp_ocp.workers import PolicyTrainer, published_weights

    run, kind = Path(args.run or ""), args.net
    overrides_file = run / ".hydra" / "overrides.yaml"
    if not (run / CHECKPOINT).is_file() or not overrides_file.is_file():
        raise SystemExit(f"error: --run {str(run)!r} is not a run directory (it needs {CHECKPOINT} and .hydra/overrides.yaml, as run.py "
                         "mode=train writes them)")
    cfg = load_config([*OmegaConf.load(overrides_file), *args.set])  # the run's config, with --set on top
    state = load_checkpoint(run / CHECKPOINT)
    if state["policy"] != "hierarchical":
        raise SystemExit(f"error: {run} trained a {state['policy']} policy; refit needs a hierarchical one (a task and a motion net)")
    domain = build_domain(cfg)
    try:  # the kept net must read what the domain builds now (--set may not change its inputs)
        check_resumable(run, state["spec"], domain.policy_spec())
    except CheckpointMismatch as e:
        raise SystemExit(f"error: {e}") from None
    torch.set_num_threads(1)
    spec_dict = state["spec"]
    spec = PolicySpec.from_saved(spec_dict)
    d_task, d_motion, d_neg = make_datasets(cfg.train)
    kept_kind = "motion" if kind == "task" else "task"
    kept = net_from_weights(spec, kept_kind, published_weights(state["trainers"][kept_kind]))
    if kind == "task":
        d_task, d_neg = d_task.load(run / "datasets"), d_neg.load(run / "datasets")
        datasets = {"D_task": d_task.sizes(), "D_neg": d_neg.sizes()}
    else:
        d_motion = d_motion.load(run / "datasets")
        datasets = {"D_motion": d_motion.sizes()}
        # one net per action or one conditioned net: as the run's motion net unless --set policy.separate_motion_nets=…
        separate = any(k.startswith("nets.1") for k in published_weights(state["trainers"]["motion"]))
        if any(kv.split("=", 1)[0] == "policy.separate_motion_nets" for kv in args.set):
            separate = cfg.policy.separate(domain)
    hidden = tuple(args.hidden) if args.hidden else cfg.policy.hidden(kind)
    extensions = dataclasses.replace(cfg.train.extensions, ema_decay=args.ema)

    def refit_config(lr: float):
        """The run's config with this fit's rate, widths and moving average."""
        policy = dataclasses.replace(cfg.policy, **{f"{kind}_lr": lr, f"{kind}_hidden": list(hidden)})
        return dataclasses.replace(cfg, policy=policy, train=dataclasses.replace(cfg.train, extensions=extensions))

    fits = []
    with Progress() as progress:
        for lr in args.lrs:
            sources = (d_task, d_neg) if kind == "task" else (d_motion, None)
            trainer = PolicyTrainer(kind, spec, *sources, cfg=refit_config(lr), separate=kind == "motion" and separate, seed=args.seed)
            bar = progress.add_task(f"{kind} lr {lr:g}: {args.steps} steps", total=args.steps)
            t0 = time.perf_counter()
            while trainer.steps < args.steps:
                trainer.step(min(1000, args.steps - trainer.steps))
                progress.update(bar, completed=trainer.steps)
            train_s = time.perf_counter() - t0

            def evaluate(net):
                task_net, motion_net = (net, kept) if kind == "task" else (kept, net)
                return evaluate_held_out(domain, hierarchical_policy(spec, task_net, motion_net), cfg.eval.seed_offset, args.problems,
                                         max_steps=cfg.eval.max_steps)

            result = evaluate(trainer.net)
            fit = {"net": kind, "lr": lr, "hidden": list(hidden), "steps": args.steps, "final_loss": trainer.last_loss, "train_s": train_s,
                   "eval": result}
            if args.ema is not None:
                fit["ema_decay"], fit["eval_averaged"] = args.ema, evaluate(trainer.policy_net)
                progress.console.print(f"{kind} lr {lr:g}, moving average ({args.ema:g}): success {fit['eval_averaged']['success_rate']:.1%}")
            if args.save:
                weights = {kind: trainer.weights(), kept_kind: kept.state_dict()}
                fit["policy_file"] = str(write_policy_file(Path(args.save) / f"refit_{kind}_lr{lr:g}.pt", "hierarchical", spec_dict, weights,
                                                           refit={"run": str(run), "net": kind, "lr": lr, "steps": args.steps}))
            fits.append(fit)
            progress.console.print(f"{kind} lr {lr:g}, {kind} net {hidden}: success {result['success_rate']:.1%} on {args.problems} held-out problems")
    return {"benchmark": "refit", "run": str(run), "net": kind, "dataset_rows": datasets, "fits": fits}


SOAK_METRICS = ("round", "elapsed_s", "Q_task", "Q_motion", "D_motion", "D_task", "D_neg", "refused_pushes", "supervised_steps", "rollouts")


def _per_hour(ts: list[float], ys: list[float]) -> float | None:
    """Least-squares slope of ys over ts (s), per hour; None with fewer than 3 points."""
    if len(ts) < 3:
        return None
    return float(np.polyfit(np.asarray(ts) / 3600.0, np.asarray(ys), 1)[0])


def soak_summary(samples: list[dict], warmup_s: float) -> dict:
    """Per process (by pid): name, first and last resident memory and descriptors, and their growth per hour after
    ``warmup_s``; per metrics column its last value and growth per hour."""
    procs: dict[int, dict] = {}
    for s in samples:
        for p in s["processes"]:
            q = procs.setdefault(p["pid"], {"name": p["name"], "t": [], "rss_mib": [], "fds": []})
            if p["name"].startswith("ray::_"):  # an actor's class, once it has run (before: default_worker.py, between calls: ray::IDLE)
                q["name"] = p["name"]
            q["t"].append(s["t_s"])
            q["rss_mib"].append(p["rss_mib"])
            q["fds"].append(p["fds"])
    out = {}
    for pid, q in procs.items():
        late = [i for i, t in enumerate(q["t"]) if t >= warmup_s]
        out[str(pid)] = {"name": q["name"], "seen_s": [q["t"][0], q["t"][-1]], "rss_mib_first": q["rss_mib"][0], "rss_mib_last": q["rss_mib"][-1],
                         "rss_mib_max": max(q["rss_mib"]), "fds_first": q["fds"][0], "fds_last": q["fds"][-1], "fds_max": max(q["fds"]),
                         "rss_mib_per_hour": _per_hour([q["t"][i] for i in late], [q["rss_mib"][i] for i in late]),
                         "fds_per_hour": _per_hour([q["t"][i] for i in late], [q["fds"][i] for i in late])}
    metrics = {}
    for key in SOAK_METRICS:
        points = [(s["t_s"], s["metrics"][key]) for s in samples if key in s.get("metrics", {})]
        late = [(t, v) for t, v in points if t >= warmup_s]
        metrics[key] = {"last": points[-1][1] if points else None, "per_hour": _per_hour(*zip(*late)) if late else None}
    return {"processes": out, "metrics": metrics}


def _soak_plot(result: dict, out: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = result["samples"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    series: dict[int, tuple[str, list, list, list]] = {}
    for s in samples:
        for p in s["processes"]:
            name, ts, rss, fds = series.setdefault(p["pid"], (result["summary"]["processes"][str(p["pid"])]["name"], [], [], []))
            ts.append(s["t_s"] / 60)
            rss.append(p["rss_mib"])
            fds.append(p["fds"])
    for pid, (name, ts, rss, fds) in sorted(series.items(), key=lambda kv: -max(kv[1][2])):
        if max(rss) >= 50:  # Ray's small helper processes would only crowd the legend
            axes[0].plot(ts, rss, label=f"{name} ({pid})")
            axes[1].plot(ts, fds, label=f"{name} ({pid})")
    axes[0].set_ylabel("resident memory (MiB)")
    axes[1].set_ylabel("open file descriptors")
    axes[0].legend(fontsize=7, ncol=2)
    rows = axes[2].twinx()  # the datasets (rows) on the right, the queues (items) on the left
    for key, ax, style in (("Q_task", axes[2], "-"), ("Q_motion", axes[2], "-"), ("D_motion", rows, "--"), ("D_neg", rows, "--")):
        pts = [(s["t_s"] / 60, s["metrics"][key]) for s in samples if key in s.get("metrics", {})]
        if pts:
            ax.plot(*zip(*pts), style, label=key, color=f"C{['Q_task', 'Q_motion', 'D_motion', 'D_neg'].index(key)}")
    axes[2].set_ylabel("queued items (solid)")
    rows.set_ylabel("dataset rows (dashed)")
    axes[2].set_xlabel("minutes")
    axes[2].legend(loc="upper left", fontsize=8)
    rows.legend(loc="center right", fontsize=8)
    fig.suptitle("bench soak: " + " ".join(o for o in result["overrides"] if not o.startswith("mode=")), fontsize=8)
    fig.tight_layout()
    stem = out.rsplit(".", 1)[0]
    paths = [f"{stem}.png", f"{stem}.svg"]
    for path in paths:
        fig.savefig(path)
    plt.close(fig)
    return paths


def bench_soak(args) -> dict:
    """A Ray training run for ``--minutes``, its process tree sampled every ``--sample-s`` (Linux /proc)."""
    import csv
    import subprocess
    import sys
    from pathlib import Path

    from tamp_ocp.runtime.procs import process_tree, sample_process

    run_dir = Path(args.run_dir or "out/bench_soak")
    run_dir.mkdir(parents=True, exist_ok=True)
    overrides = ["mode=train", "runtime=ray", f"budget.minutes={args.minutes}", *args.set]
    out = args.out or "bench_soak.json"
    with open(run_dir / "soak_run.log", "ab") as log:
        run = subprocess.Popen([sys.executable, str(Path(__file__).resolve().parents[1] / "run.py"), *overrides, f"hydra.run.dir={run_dir}"],
                               stdout=log, stderr=subprocess.STDOUT)
    result = {"benchmark": "soak", "overrides": overrides, "run_dir": str(run_dir), "sample_s": args.sample_s, "warmup_s": 60.0 * args.warmup_min,
              "host": platform.node(), "cpus": os.cpu_count(), "samples": []}
    t0 = time.perf_counter()
    with Progress() as bar:
        job = bar.add_task("soak", total=60.0 * args.minutes)
        while run.poll() is None:
            metrics = {}
            if (run_dir / "metrics.csv").exists():
                rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
                metrics = {k: float(rows[-1][k]) for k in SOAK_METRICS if rows and rows[-1].get(k) not in (None, "")}
            procs = [p for p in map(sample_process, process_tree(run.pid)) if p is not None]
            result["samples"].append({"t_s": time.perf_counter() - t0, "processes": procs, "metrics": metrics})
            result["summary"] = soak_summary(result["samples"], result["warmup_s"])
            write_json(out, result)
            bar.update(job, completed=time.perf_counter() - t0,
                       description=f"soak: {len(procs)} processes, {sum(p['rss_mib'] for p in procs):.0f} MiB, Q_task {metrics.get('Q_task', '-')}")
            deadline = time.perf_counter() + args.sample_s
            while run.poll() is None and time.perf_counter() < deadline:
                time.sleep(1.0)
    result["returncode"] = run.returncode
    if args.plot and result["samples"]:
        result["plots"] = _soak_plot(result, out)
    return result


def bench_policy(args) -> dict:
    """Hierarchical policy step latency at batch 1 on the CPU (median and p90 over ``--problems`` × 100 calls)."""
    import torch
    from tensordict import TensorDict

    from tamp_ocp.policy import MotionPolicyNet, PolicySpec, TaskPolicyNet, hierarchical_policy

    torch.set_num_threads(1)
    out = {"benchmark": "policy", "by_objects": {}}
    for n in args.objects:
        spec = PolicySpec(**make_domain(args.domain, n_objects=n).policy_spec())
        policy = hierarchical_policy(spec, TaskPolicyNet(spec), MotionPolicyNet(spec))
        td = TensorDict({"observation": torch.randn(1, spec.obs_dim)}, batch_size=[1])
        times = []
        with torch.no_grad():
            for i in range(100 * args.problems + 50):
                t0 = time.perf_counter()
                policy(td.clone())
                if i >= 50:  # warm-up
                    times.append(time.perf_counter() - t0)
        out["by_objects"][str(n)] = {"median_ms": 1e3 * _pct(times, 50), "p90_ms": 1e3 * _pct(times, 90), "calls": len(times)}
        print(f"{n} objects: hierarchical policy step {1e3 * _pct(times, 50):.3f} ms median at batch 1")
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m tamp_ocp.bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("which", choices=["tamp", "ocp", "accel", "progress", "policy", "learn", "refit", "soak"])
    parser.add_argument("--checkpoints", nargs="*", default=[], help="accel: policy checkpoints (points of training)")
    parser.add_argument("--deviation-weight", type=float, default=TrainConfig.deviation_weight)
    parser.add_argument("--variants", nargs="+", default=None,
                        help="accel: the starts to compare beside cold (default: every one the domain has): policy policy_simulator")
    parser.add_argument("--domain", default="pick2d")
    parser.add_argument("--objects", type=int, nargs="+", default=[1, 2, 5])
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--solver", default="sqp", choices=["sqp", "ipopt"])
    parser.add_argument("--seed-offset", type=int, default=100000)
    parser.add_argument("--planner-timeout", type=float, default=30.0)
    parser.add_argument("--noise", type=float, default=0.2)
    parser.add_argument("--max-steps", type=int, default=EvalConfig.max_steps, help="progress: control steps per episode")
    parser.add_argument("--minutes", type=float, default=60.0, help="learn: wall-clock training budget per run; soak: the run's budget")
    parser.add_argument("--sample-s", type=float, default=60.0, help="soak: seconds between samples")
    parser.add_argument("--warmup-min", type=float, default=10.0, help="soak: minutes left out of the growth fits (start-up)")
    parser.add_argument("--plot", action="store_true", help="soak: draw the samples next to --out (PNG + SVG; matplotlib)")
    parser.add_argument("--iterations", type=int, default=None, help="learn: or stop after this many iterations")
    parser.add_argument("--set", nargs="*", default=[], help="learn: Hydra overrides, e.g. feedback=full policy=hierarchical; "
                        "refit: dotted keys of the run's config that change only the refitted net, e.g. policy.separate_motion_nets=true (motion)")
    parser.add_argument("--run-dir", default=None, help="learn: where the run directories go (out/bench_learn); soak: the run's (out/bench_soak)")
    parser.add_argument("--run", default=None, help="refit: a run directory (run.py mode=train) whose datasets to refit on")
    parser.add_argument("--net", default="task", choices=["task", "motion"], help="refit: which net to refit (the other is the run's)")
    parser.add_argument("--steps", type=int, default=60000, help="refit: gradient steps per fit")
    parser.add_argument("--lrs", type=float, nargs="+", default=[2e-4, 1e-3], help="refit: learning rates, one fit each")
    parser.add_argument("--hidden", type=int, nargs="*", default=None, help="refit: task-net widths (default: the run's)")
    parser.add_argument("--seed", type=int, default=0, help="refit: initialisation seed")
    parser.add_argument("--ema", type=float, default=None,
                        help="refit: also keep a moving average of the weights with this decay, evaluated beside the last iterate")
    parser.add_argument("--save", default=None, help="refit: also write each refitted policy to DIR/refit_<net>_lr<lr>.pt (mode=eval reads it)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    result = {"tamp": bench_tamp, "ocp": bench_ocp, "accel": bench_accel, "progress": bench_progress, "policy": bench_policy, "learn": bench_learn,
              "refit": bench_refit, "soak": bench_soak}[args.which](args)
    result["wall_time_s"] = time.perf_counter() - t0
    out = args.out or f"bench_{args.which}.json"
    write_json(out, result)
    if args.which == "tamp":
        for n, r in result["by_objects"].items():
            print(f"{n} objects: success {r['success_rate']:.0%}, first action median {r['time_to_first_action_s']['median']}, "
                  f"total median {r['total_time_s']['median']:.2f}s p90 {r['total_time_s']['p90']:.2f}s")
    elif args.which == "ocp":
        print(f"{result['n_ocps']} OCPs: cold/warm time ratio {result['time_ratio_cold_over_warm']}, iterations "
              f"{result['median_cold_iterations']} vs {result['median_warm_iterations']}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

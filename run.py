"""tamp_ocp entry point (Hydra). Reads top to bottom:

    python run.py                                        # embedded default: 1 min of learning, 1-object pick2d, inline
    python run.py +experiment=pick2d_2obj                # a named, reproducible run (conf/experiment/)
    python run.py mode=plan domain.n_objects=2 seed=0 hydra.run.dir=out/p2
    python run.py mode=train resume=out/t1 hydra.run.dir=out/t1          # continue a killed run
    python run.py mode=eval checkpoint=out/t1 eval.problems=200

1. compose the config (conf/ against tamp_ocp/schema.py; a bad key or value is a named error, exit 2);
2. build the domain, the task planner and the TAMP expert from it;
3. plan: sample the problem of ``seed``, solve it (plan, refine, execute, replan), write result.json;
   train: run the learning loop in the chosen runtime, with checkpoints, metrics and datasets in the run dir;
   eval: run the checkpoint's policy alone on held-out problems, write eval.json.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tamp_ocp.config import build_expert, build_runtime, explain, register_configs, to_config
from tamp_ocp.errors import ConfigError, RunDirError, TampOcpError
from tamp_ocp.io import write_json
from tamp_ocp.runtime.run_dir import check_run_dir
from tamp_ocp.tamp import one_line, write_run

register_configs()


@hydra.main(version_base=None, config_path="conf", config_name="config")
def main(dict_cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        cfg = to_config(dict_cfg)
        domain, expert = build_expert(cfg)
        runtime = build_runtime(cfg, domain, expert, out_dir) if cfg.mode == "train" else None
    except TampOcpError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)

    if cfg.mode == "plan":
        sim = domain.make_sim()
        if cfg.checkpoint:  # each OCP starts from the checkpoint's motion policy, as the motion planner's do (τ̂ kept beside it)
            from tamp_ocp.runtime import motion_policy_from_checkpoint
            from tamp_ocp.workers import policy_initializer

            state = load_checkpoint_or_exit(cfg.checkpoint)
            motion = or_exit(motion_policy_from_checkpoint, state, domain=domain)
            expert.initializer = policy_initializer(domain, sim, motion, cfg.train.deviation_weight)
        problem = domain.sample_problem(cfg.seed)
        expert.record_iterates = True  # the viewer draws them (python -m viz)
        result = expert.solve(sim, problem)
        summary = write_run(out_dir, result, domain, problem)
        print(one_line(summary))
        print(f"wrote {out_dir / 'result.json'} and {out_dir / 'trajectory.npz'}")

    elif cfg.mode == "train":
        if cfg.resume:
            try:
                runtime.resume(cfg.resume)  # a damaged, hostile or other-spec checkpoint: a named error, nothing written
            except TampOcpError as e:
                runtime.shutdown()
                print(f"error: {e}", file=sys.stderr)
                sys.exit(2)
            print(f"resumed from {cfg.resume} at iteration {runtime.iteration}")
            if cfg.budget_s is not None and runtime.elapsed_s >= cfg.budget_s:  # budget.minutes counts the whole run
                print(f"note: the run has trained {runtime.elapsed_s / 60:.1f} of budget.minutes={cfg.budget_s / 60:g}: nothing more "
                      f"to do; budget.minutes is the whole run's, so raise it to train on", file=sys.stderr)
        final = runtime.run(budget_s=cfg.budget_s, max_iterations=cfg.budget.iterations)
        runtime.shutdown()
        print("trained:", ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in final.items()))
        datasets = f" and {out_dir / 'datasets'}" if (out_dir / "datasets").exists() else ""  # policy=ppo keeps none
        print(f"wrote {out_dir / 'checkpoint.pt'}, {out_dir / 'metrics.csv'}{datasets}")
        if cfg.eval.after_training:  # a sweep's job: success against training time, for python -m tamp_ocp.report
            from tamp_ocp.runtime.evaluation import evaluate_snapshots

            progress = evaluate_snapshots(domain, out_dir, cfg.eval.seed_offset, cfg.eval.problems, cfg.eval.max_steps)
            write_json(out_dir / "progress.json", progress)
            print("progress: " + ", ".join(f"{p['checkpoint']} {p['success']:.0%}" for p in progress["points"]))

    else:
        from tamp_ocp.runtime import evaluate_held_out, policy_from_checkpoint

        path = checkpoint_path(cfg.checkpoint)
        state = load_checkpoint_or_exit(cfg.checkpoint)
        policy = or_exit(policy_from_checkpoint, state, switch_margin=cfg.eval.switch_margin, domain=domain)
        result = evaluate_held_out(domain, policy, cfg.eval.seed_offset, cfg.eval.problems, max_steps=cfg.eval.max_steps,
                                   record=cfg.eval.record, record_dir=out_dir / "rollouts")
        result["checkpoint"], result["switch_margin"] = str(path), cfg.eval.switch_margin
        write_json(out_dir / "eval.json", result)
        print(f"eval: success_rate={result['success_rate']:.3f} mean_distance={result['mean_object_target_distance']:.3f} "
              f"over {result['problems']} problems; wrote {out_dir / 'eval.json'}")


def checkpoint_path(checkpoint) -> Path:
    """``checkpoint`` (a run directory holding checkpoint.pt, or a .pt file) as the .pt file's path; exit 2 otherwise."""
    from tamp_ocp.runtime import CHECKPOINT

    path = Path(str(checkpoint or ""))
    path = path / CHECKPOINT if path.is_dir() else path
    if not path.is_file() or path.suffix != ".pt":
        print(f"error: {ConfigError('checkpoint', checkpoint, 'a run directory holding checkpoint.pt, or a .pt file')}", file=sys.stderr)
        sys.exit(2)
    return path


def load_checkpoint_or_exit(checkpoint) -> dict:
    """The checkpoint's state (weights_only: a file naming code to run is refused before it is unpickled); exit 2 with
    the named error of a damaged, hostile or foreign file."""
    from tamp_ocp.runtime import load_checkpoint

    return or_exit(load_checkpoint, checkpoint_path(checkpoint))


def or_exit(make, *args, **kwargs):
    """``make(*args, **kwargs)``; exit 2 with its named error (e.g. a checkpoint trained on other inputs than the domain
    gives)."""
    try:
        return make(*args, **kwargs)
    except TampOcpError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    # Hydra's composition errors (unknown key, wrong type, unknown option) come back here to be named: see explain()
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    try:
        for arg in sys.argv[1:]:  # Hydra creates the run directory before main(): one it cannot create is named here
            if arg.startswith("hydra.run.dir="):
                check_run_dir(arg.partition("=")[2])
        main()
    except Exception as e:  # noqa: BLE001 - only the ones explain() recognises are turned into a message
        named = e if isinstance(e, RunDirError) else explain(e)
        if named is None:
            raise
        print(f"error: {named}", file=sys.stderr)
        sys.exit(2)

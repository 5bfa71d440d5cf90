"""tamp_ocp entry point (Hydra). Reads top to bottom:

    python run.py                                   # embedded default: 1 min of learning, 1-object pick2d, inline
    python run.py domain=robosuite feedback=full budget.minutes=40         # learn robosuite PickPlace (cereal)
    python run.py mode=plan domain.n_objects=2 seed=0 hydra.run.dir=out/p2
    python run.py mode=train domain.n_objects=1 feedback=motion budget.minutes=30 hydra.run.dir=out/t1
    python run.py mode=train resume=out/t1 hydra.run.dir=out/t1          # continue a killed run
    python run.py mode=eval checkpoint=out/t1 eval.problems=200

1. build the domain, the task planner and the TAMP expert from the config;
2. plan: sample the problem of ``seed``, solve it (plan, refine, execute, replan), write result.json;
   train: run the learning loop in the chosen runtime, with checkpoints, metrics and datasets in the run dir;
   eval: run the checkpoint's policy alone on held-out problems, write eval.json.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tamp_ocp.config import build_expert, build_runtime, check_mode, switch_margin
from tamp_ocp.errors import ConfigError, TampOcpError
from tamp_ocp.io import write_json
from tamp_ocp.tamp import one_line, write_run


@hydra.main(version_base=None, config_path="conf", config_name="config")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        mode = check_mode(cfg.mode)
        domain, expert = build_expert(cfg)
        runtime = build_runtime(cfg, domain, expert, out_dir) if mode == "train" else None
        margin = switch_margin(cfg)
    except TampOcpError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)

    if mode == "plan":
        sim = domain.make_sim()
        problem = domain.sample_problem(int(cfg.seed))
        result = expert.solve(sim, problem)
        summary = write_run(out_dir, result, domain, problem)
        print(one_line(summary))
        print(f"wrote {out_dir / 'result.json'} and {out_dir / 'trajectory.npz'}")

    elif mode == "train":
        budget_s = None if cfg.budget.minutes is None else 60.0 * float(cfg.budget.minutes)
        if cfg.resume:
            runtime.resume(cfg.resume)
            print(f"resumed from {cfg.resume} at iteration {runtime.iteration}")
        final = runtime.run(budget_s=budget_s, max_iterations=cfg.budget.iterations)
        if cfg.runtime.name == "ray":
            runtime.shutdown()
        print("trained:", ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in final.items()))
        print(f"wrote {out_dir / 'checkpoint.pt'}, {out_dir / 'metrics.csv'} and {out_dir / 'datasets'}")

    else:
        from tamp_ocp.runtime import CHECKPOINT, evaluate_held_out, policy_from_checkpoint

        path = Path(str(cfg.checkpoint or ""))
        path = path / CHECKPOINT if path.is_dir() else path
        if not path.is_file() or path.suffix != ".pt":
            print(f"error: {ConfigError('checkpoint', str(cfg.checkpoint), 'a run directory holding checkpoint.pt, or a .pt file')}", file=sys.stderr)
            sys.exit(2)
        policy = policy_from_checkpoint(torch.load(path, weights_only=False), switch_margin=margin)
        result = evaluate_held_out(domain, policy, int(cfg.eval.seed_offset), int(cfg.eval.problems), max_steps=int(cfg.eval.max_steps))
        result["checkpoint"], result["switch_margin"] = str(path), margin
        write_json(out_dir / "eval.json", result)
        print(f"eval: success_rate={result['success_rate']:.3f} mean_distance={result['mean_object_target_distance']:.3f} "
              f"over {result['problems']} problems; wrote {out_dir / 'eval.json'}")


if __name__ == "__main__":
    main()

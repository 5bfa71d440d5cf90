"""tamp_ocp entry point (Hydra). Reads top to bottom:

    python run.py                                   # embedded default: one 1-object pick2d problem
    python run.py mode=plan domain.n_objects=2 seed=0 hydra.run.dir=out/p2
    python run.py ocp=ipopt                         # compare the IPOPT path

1. build the domain, the task planner and the TAMP expert from the config;
2. sample the problem of ``seed`` and solve it: plan, refine, execute in the simulator, replan on failure;
3. write ``result.json`` and ``trajectory.npz`` into the run directory and print a one-line summary.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tamp_ocp.config import build_expert, check_mode
from tamp_ocp.errors import TampOcpError
from tamp_ocp.tamp import one_line, write_run


@hydra.main(version_base=None, config_path="conf", config_name="config")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        check_mode(cfg.mode)
        domain, expert = build_expert(cfg)
    except TampOcpError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)

    sim = domain.make_sim()
    problem = domain.sample_problem(int(cfg.seed))
    result = expert.solve(sim, problem)

    summary = write_run(out_dir, result, domain, problem)
    print(one_line(summary))
    print(f"wrote {out_dir / 'result.json'} and {out_dir / 'trajectory.npz'}")


if __name__ == "__main__":
    main()

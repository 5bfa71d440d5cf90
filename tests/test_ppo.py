"""policy=ppo, the report's PPO baseline in TorchRL: a few tiny updates write metrics and a checkpoint that
mode=eval runs (the Gaussian's mean), a resumed run continues its counts, parallel environments collect as one."""

import csv

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from tamp_ocp.config import build_expert, build_runtime, load_config
from tamp_ocp.errors import ConfigError
from tamp_ocp.runtime import evaluate_held_out, load_checkpoint, policy_from_checkpoint

TINY = ["policy=ppo", "policy.ppo.steps=16", "policy.ppo.epochs=2", "policy.ppo.minibatch=8", "policy.ppo.envs=1", "rollouts.max_steps=10"]


def runtime(tmp_path, *extra):
    cfg = load_config([*TINY, *extra])
    domain, expert = build_expert(cfg)
    return build_runtime(cfg, domain, expert, tmp_path), domain


def test_ppo_updates_write_metrics_and_a_checkpoint_that_eval_runs_and_a_resume_continues(tmp_path):
    rt, domain = runtime(tmp_path)
    before = {k: v.clone() for k, v in rt.actor.state_dict().items()}
    final = rt.run(max_iterations=2, progress=False)
    rt.shutdown()
    assert final["frames"] == 32 and final["updates"] == 2 * 2 * 2 and final["episodes"] >= 3  # 10-step episodes, 16 steps a batch
    assert any(not torch.equal(before[k], v) for k, v in rt.actor.state_dict().items())
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [int(r["iteration"]) for r in rows] == [1, 2] and float(rows[-1]["batch_distance_m"]) > 0
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    policy = policy_from_checkpoint(state)
    obs = TensorDict({"observation": torch.randn(4, domain.observation_size)}, [4])
    a, b = policy(obs.clone()), policy(obs.clone())
    assert torch.equal(a["action"], b["action"]) and torch.allclose(a["action"], a["loc"])  # evaluation takes the mean
    result = evaluate_held_out(domain, policy, 1000000, 2, max_steps=10)
    assert result["problems"] == 2 and np.isfinite(result["mean_object_target_distance"])
    resumed, _ = runtime(tmp_path)
    resumed.resume(tmp_path)
    assert resumed.iteration == 2 and resumed.counts["frames"] == 32
    assert all(torch.equal(state["trainers"]["ppo"]["net"][k], v) for k, v in resumed.actor.state_dict().items())
    assert resumed.run(max_iterations=3, progress=False)["frames"] == 48
    resumed.shutdown()


def test_ppo_collects_from_parallel_environments_and_takes_no_feedback(tmp_path):
    rt, _ = runtime(tmp_path, "policy.ppo.envs=2")
    try:
        assert rt.run(max_iterations=1, progress=False)["frames"] == 32  # 16 steps from each of two processes
    finally:
        rt.shutdown()
    with pytest.raises(ConfigError, match="none while policy=ppo"):
        load_config([*TINY, "feedback=full"])
    with pytest.raises(ConfigError, match="inline while policy=ppo"):
        load_config([*TINY, "runtime=ray"])

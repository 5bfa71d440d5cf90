"""bench learn as a user runs it: its evaluation is the one ``run.py mode=eval`` gives on the run's checkpoint."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tamp_ocp.bench import main as bench_main

ROOT = Path(__file__).resolve().parents[1]


def test_bench_learn_evaluates_the_trained_checkpoint_on_the_held_out_seeds(tmp_path):
    small = ["train.steps_per_iteration=2", "eval.max_steps=15", "train.checkpoint_every_s=1000"]
    out = tmp_path / "bench_learn.json"
    subprocess.run([sys.executable, "-m", "tamp_ocp.bench", "learn", "--objects", "1", "--iterations", "2", "--problems", "2",
                    "--run-dir", str(tmp_path / "runs"), "--out", str(out), "--set", *small], cwd=ROOT, check=True, timeout=300,
                   capture_output=True)
    run = json.loads(out.read_text())["runs"][0]
    assert run["train"]["iteration"] == 2 and run["eval"]["problems"] == 2
    subprocess.run([sys.executable, "run.py", "mode=eval", f"checkpoint={run['run_dir']}", "eval.problems=2", "eval.max_steps=15",
                    f"hydra.run.dir={tmp_path / 'eval'}"], cwd=ROOT, check=True, timeout=300, capture_output=True)
    independent = json.loads((tmp_path / "eval" / "eval.json").read_text())
    for key in ("success_rate", "mean_object_target_distance", "mean_steps", "failed_seeds", "pushed_distance"):
        assert run["eval"][key] == independent[key], key
    assert len(independent["pushed_distance"]) == 2 and min(independent["pushed_distance"]) >= 0
    # with open fingers nothing is held, so the unheld travel includes the open-finger travel
    assert all(u >= p - 1e-9 for u, p in zip(independent["unheld_distance"], independent["pushed_distance"]))
    # 15 steps cannot finish a pick and place: both held-out problems (eval.seed_offset onwards) are failures
    assert independent["success_rate"] == 0 and independent["failed_seeds"] == [1000000, 1000001]
    # bench progress on the same checkpoint and problems: its episodes are the evaluation's (steps, failures), the
    # chosen actions cover every step, and no atom is reached by more episodes than there are
    progress = tmp_path / "progress.json"
    subprocess.run([sys.executable, "-m", "tamp_ocp.bench", "progress", "--checkpoints", f"{run['run_dir']}/checkpoint.pt", "--objects", "1",
                    "--problems", "2", "--max-steps", "15", "--seed-offset", "1000000", "--out", str(progress)], cwd=ROOT, check=True,
                   timeout=300, capture_output=True)
    point = json.loads(progress.read_text())["points"][0]
    assert [e["seed"] for e in point["episodes"]] == independent["failed_seeds"] and point["success"] == 0
    assert all(sum(k for _, k in e["actions"]) == e["steps"] for e in point["episodes"])
    assert sum(e["steps"] for e in point["episodes"]) / 2 == independent["mean_steps"]
    assert max(point["reached"].values()) <= 2 and point["reached"]["(handempty)"] == 2  # every episode starts with empty fingers


def test_bench_refit_trains_a_fresh_net_on_the_runs_datasets(tmp_path):
    """bench refit on a tiny run.py run: its evaluation is the one ``run.py mode=eval`` gives on the policy file it
    saves, which holds a new task (or motion) net beside the run's own other net; the rows it trained on are the run's."""
    import torch

    from tamp_ocp.data import Dataset
    from tamp_ocp.runtime import load_checkpoint

    run_dir, small = tmp_path / "run", ["eval.max_steps=15"]
    subprocess.run([sys.executable, "run.py", "mode=train", "budget.iterations=2", "train.steps_per_iteration=2", *small,
                    f"hydra.run.dir={run_dir}"], cwd=ROOT, check=True, timeout=300, capture_output=True)
    out = tmp_path / "refit.json"
    subprocess.run([sys.executable, "-m", "tamp_ocp.bench", "refit", "--run", str(run_dir), "--steps", "30", "--lrs", "1e-3",
                    "--problems", "2", "--save", str(tmp_path / "refit"), "--out", str(out)], cwd=ROOT, check=True, timeout=300,
                   capture_output=True)
    result = json.loads(out.read_text())
    fit = result["fits"][0]
    assert fit["lr"] == 1e-3 and fit["steps"] == 30 and fit["eval"]["problems"] == 2
    assert result["dataset_rows"]["D_task"] == Dataset("D_task").load(run_dir / "datasets").sizes()
    subprocess.run([sys.executable, "run.py", "mode=eval", f"checkpoint={fit['policy_file']}", "eval.problems=2", *small,
                    f"hydra.run.dir={tmp_path / 'eval'}"], cwd=ROOT, check=True, timeout=300, capture_output=True)
    independent = json.loads((tmp_path / "eval" / "eval.json").read_text())
    for key in ("success_rate", "mean_object_target_distance", "mean_steps", "failed_seeds"):
        assert fit["eval"][key] == independent[key], key
    saved, trained = load_checkpoint(fit["policy_file"]), load_checkpoint(run_dir / "checkpoint.pt")
    for name, w in trained["trainers"]["motion"]["net"].items():
        assert torch.equal(saved["trainers"]["motion"]["net"][name], w), name
    assert not all(torch.equal(saved["trainers"]["task"]["net"][k], w) for k, w in trained["trainers"]["task"]["net"].items())
    assert saved["spec"] == trained["spec"]  # the run's inputs
    # --net motion: new motion nets, one per action, beside the run's own task net
    subprocess.run([sys.executable, "-m", "tamp_ocp.bench", "refit", "--run", str(run_dir), "--net", "motion", "--steps", "30", "--lrs", "1e-3",
                    "--problems", "2", "--save", str(tmp_path / "refit"), "--out", str(out), "--set", "policy.separate_motion_nets=true"],
                   cwd=ROOT, check=True, timeout=300, capture_output=True)
    result = json.loads(out.read_text())
    fit = result["fits"][0]
    assert result["net"] == fit["net"] == "motion" and fit["policy_file"].endswith("refit_motion_lr0.001.pt")
    assert result["dataset_rows"]["D_motion"] == Dataset("D_motion").load(run_dir / "datasets").sizes()
    saved = load_checkpoint(fit["policy_file"])
    for name, w in trained["trainers"]["task"]["net"].items():
        assert torch.equal(saved["trainers"]["task"]["net"][name], w), name
    assert saved["trainers"]["motion"]["net"]["nets.0.0.weight"].shape == trained["trainers"]["motion"]["net"]["nets.0.0.weight"].shape
    n_actions = saved["spec"]["heads"]["action"]
    assert {k.split(".")[1] for k in saved["trainers"]["motion"]["net"]} == {str(i) for i in range(n_actions)} and n_actions > 1
    assert {k.split(".")[1] for k in trained["trainers"]["motion"]["net"]} == {"0"}
    subprocess.run([sys.executable, "run.py", "mode=eval", f"checkpoint={fit['policy_file']}", "eval.problems=2", *small,
                    f"hydra.run.dir={tmp_path / 'eval_motion'}"], cwd=ROOT, check=True, timeout=300, capture_output=True)
    independent = json.loads((tmp_path / "eval_motion" / "eval.json").read_text())
    for key in ("success_rate", "mean_object_target_distance", "mean_steps", "failed_seeds"):
        assert fit["eval"][key] == independent[key], key
    # refused before any fit (in this process: bench's main as the command line calls it)
    with pytest.raises(SystemExit, match="another policy spec") as e:
        bench_main(["refit", "--run", str(run_dir), "--set", "domain.n_objects=2"])
    assert "obs_dim" in str(e.value)
    for net in ("task", "motion"):  # a key that changes what the kept net's policy reads is refused for either net
        with pytest.raises(SystemExit, match="binary_controls"):
            bench_main(["refit", "--run", str(run_dir), "--net", net, "--set", "domain.binary_gripper=false"])
    with pytest.raises(SystemExit, match="is not a run directory"):
        bench_main(["refit", "--run", str(tmp_path)])


def test_the_soak_samples_a_process_tree_and_fits_growth_per_hour(tmp_path):
    import os
    import time

    from tamp_ocp.bench import soak_summary
    from tamp_ocp.runtime.procs import process_tree, sample_process

    child = subprocess.Popen([sys.executable, "-c", "import subprocess, time; p = subprocess.Popen(['sleep', '30']); time.sleep(30)"])
    try:
        for _ in range(100):  # until the grandchild exists
            tree = process_tree(os.getpid())
            if len(tree) >= 3:
                break
            time.sleep(0.05)
        assert tree[0] == os.getpid() and child.pid in tree and len(tree) >= 3
        me = sample_process(os.getpid())
        assert me["name"] == "python -m pytest" or me["name"].endswith(("pytest", ".py")), me["name"]
        assert abs(me["fds"] - len(os.listdir("/proc/self/fd"))) <= 2 and me["rss_mib"] > 10
        assert sample_process(2**22 + 12345) is None  # no such process
    finally:
        child.kill()
    samples = [{"t_s": 60.0 * i, "processes": [{"pid": 7, "name": "ray::_PlannerActor" if i else "ray::IDLE", "rss_mib": 100 + 0.5 * i,
                                                "fds": 40}], "metrics": {"Q_task": 10.0 * i}} for i in range(30)]
    summary = soak_summary(samples, warmup_s=600)
    p = summary["processes"]["7"]
    assert p["name"] == "ray::_PlannerActor" and abs(p["rss_mib_per_hour"] - 30.0) < 1e-6 and abs(p["fds_per_hour"]) < 1e-9
    assert abs(summary["metrics"]["Q_task"]["per_hour"] - 600.0) < 1e-6 and summary["metrics"]["Q_task"]["last"] == 290.0
    from tamp_ocp.bench import _soak_plot

    paths = _soak_plot({"samples": samples, "summary": summary, "overrides": ["runtime=ray"]}, str(tmp_path / "soak.json"))
    assert [p.rsplit(".", 1)[1] for p in paths] == ["png", "svg"] and all(Path(p).stat().st_size > 1000 for p in paths)

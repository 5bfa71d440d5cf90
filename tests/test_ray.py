"""runtime=ray: real actors for the task planner, a motion planner, a structured-rollout worker and both
trainers, queue and dataset actors. Two rounds with full feedback fill D_motion, train, run structured rollouts
(from the second round, once there are weights; their steps labelled by the planner) and write metrics and a
checkpoint the evaluator can load; a resumed run continues from that checkpoint with every saved row and the
workers' counts."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tamp_ocp.config import load_config
from tamp_ocp.data import Dataset
from tamp_ocp.runtime import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def ray_train(run_dir, *extra):
    return subprocess.run([sys.executable, "run.py", "mode=train", "runtime=ray", "runtime.num_cpus=3", "runtime.round_s=8",
                           "budget.minutes=null", "feedback=full", f"hydra.run.dir={run_dir}", *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ray_rounds_supervise_roll_out_train_checkpoint_and_resume(tmp_path):
    part2 = ("part2=online_classifier", "part2.labeller=scripted")  # Part 2 in the driver: every episode labelled, the marks planned first
    r = ray_train(tmp_path, "budget.iterations=2", "train.snapshot_every_s=1", "train.extensions.planner_labels=true",
                  "train.extensions.planner_label_ties=planner", *part2)
    assert r.returncode == 0, r.stderr[-3000:]
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["iteration"] == 2 and set(state["trainers"]) == {"task", "motion"}
    snapshots = sorted((tmp_path / "snapshots").glob("*.pt"))  # one per round (each longer than 1 s)
    assert [p.name for p in snapshots] == ["policy_it000001.pt", "policy_it000002.pt"]
    last = load_checkpoint(snapshots[-1])  # nothing trained between it and the final checkpoint
    for kind in ("task", "motion"):
        saved = state["trainers"][kind]["net"]
        assert all(torch.equal(saved[k], v) for k, v in last["trainers"][kind]["net"].items())
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [int(row["round"]) for row in rows] == [1, 2]
    assert int(rows[0]["supervised_steps"]) > 0 and int(rows[0]["rollouts"]) == 0  # no weights yet in round 1
    assert int(rows[1]["rollouts"]) > 0
    saved = {name: len(Dataset(name).load(tmp_path / "datasets")) for name in ("D_task", "D_motion", "D_neg")}
    assert saved["D_motion"] > 0 and saved["D_task"] > 0
    steps = state["trainers"]["motion"]["steps"]
    counts = state["worker_counts"]  # the cumulative counts of round 2's metrics row, which a resumed run continues
    assert counts["motion"]["supervised_steps"] == int(rows[1]["supervised_steps"]) and counts["rollouts"]["rollouts"] == int(rows[1]["rollouts"])
    assert int(rows[0]["labelled_rows"]) == 0 < counts["rollouts"]["labelled_rows"] == int(rows[1]["labelled_rows"])  # every step of every episode
    assert int(rows[1]["q_roll_refused"]) == 0 == counts["rollouts"]["q_roll_refused"]  # the driver drains Q_roll every round
    lines = (tmp_path / "labels.jsonl").read_text().splitlines()  # the scripted person: a mark or an 'uncertain' per episode
    assert len(lines) == int(rows[1]["label_lines"]) >= int(rows[1]["rollouts"]) > 0 and state["part2"]["label_lines"] == len(lines)

    r = ray_train(tmp_path, f"resume={tmp_path}", "budget.iterations=3", "train.extensions.planner_labels=true", *part2)
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"resumed from {tmp_path} at iteration 2" in r.stdout
    after = load_checkpoint(tmp_path / "checkpoint.pt")
    assert after["iteration"] == 3 and after["trainers"]["motion"]["steps"] > steps
    last = list(csv.DictReader(open(tmp_path / "metrics.csv")))[-1]
    assert int(last["round"]) == 3 and int(last["label_lines"]) >= len(lines)  # the labels file goes on
    for kind, key in (("motion", "supervised_steps"), ("motion", "plans_done"), ("motion", "plans_from_new"), ("rollouts", "rollouts"),
                      ("rollouts", "labelled_rows")):
        assert after["worker_counts"][kind][key] == int(last[key]) >= counts[kind][key]
    for name, n in saved.items():
        assert len(Dataset(name).load(tmp_path / "datasets")) >= n


def test_more_actors_than_cpus_is_refused_with_the_fix(tmp_path):
    import ray

    from tamp_ocp.config import build_expert, build_runtime
    from tamp_ocp.errors import ConfigError

    cfg = load_config(["mode=train", "runtime=ray", "runtime.num_cpus=2", "feedback=full", "runtime.motion_workers=2"])
    domain, expert = build_expert(cfg)
    try:
        with pytest.raises(ConfigError) as e:  # run.py prints it and exits 2, as every ConfigError (tests/test_run.py)
            build_runtime(cfg, domain, expert, tmp_path)
    finally:
        ray.shutdown()
    assert "runtime.num_cpus=4" in str(e.value) and "for 4 actors" in str(e.value)  # (a niceness out of range: tests/test_config.py)


def test_the_dataset_actor_samples_the_rollout_labels_of_d_task_as_the_inline_runtime():
    from tensordict import TensorDict

    from tamp_ocp.runtime.ray_runtime import _DatasetActor  # the actor's class, called in this process

    sets = _DatasetActor(load_config().train, 0)
    for source, label in (("optimal", 0), ("rollout", 1)):
        sets.extend("D_task", TensorDict({"label": torch.full((40,), label)}, batch_size=[40]), source)
    share = (sets.sample("D_task", 2000)["label"] == 1).float().mean().item()
    assert abs(share - 0.5) < 0.05  # the default mix weighs planner and rollout labels 1 : 1


def test_prefetched_batches_are_drawn_from_every_source_and_a_full_q_roll_actor_counts_what_it_refuses():
    # a trainer's k batches come from one draw of k·n rows, which the dataset returns ordered by source
    import ray
    from tensordict import TensorDict

    from tamp_ocp.runtime.ray_runtime import RemoteDataset, RemoteRollouts, _DatasetActor, _QueueActor
    from tamp_ocp.workers.part2 import PolicyRollout

    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        actor = ray.remote(num_cpus=0)(_DatasetActor).remote(load_config().train, 0)
        for source, label in (("optimal", 0), ("rollout", 1)):
            RemoteDataset(actor, "D_task").extend(TensorDict({"label": torch.full((40,), label)}, batch_size=[40]), source)
        d = RemoteDataset(actor, "D_task", prefetch=8)
        shares = [(d.sample(64)["label"] == 1).float().mean().item() for _ in range(8)]
        assert all(0.25 < s < 0.75 for s in shares), shares
        # Q_roll's actor full (the driver has not drained it): the push is refused and counted, the queue keeps its own
        q_roll = RemoteRollouts(ray.remote(num_cpus=0)(_QueueActor).remote("Q_roll", 2), base=5)
        for _ in range(3):
            q_roll.push(PolicyRollout(np.zeros((2, 3)), np.zeros((2, 1), np.float32), np.zeros(1), False, q_roll.pushed))
        assert q_roll.dropped == 1 and q_roll.pushed == 8 and ray.get(q_roll.h.size.remote()) == 2
        assert ray.get(q_roll.h.pop.remote()).number == 5  # oldest first
    finally:
        ray.shutdown()


def test_a_trainer_actor_runs_at_its_niceness_and_trains_on_the_dataset_actors_rows():
    import ray
    from tensordict import TensorDict

    from tamp_ocp.domains import make_domain
    from tamp_ocp.runtime.ray_runtime import RemoteDataset, _DatasetActor, _TrainerActor

    spec = make_domain("pick2d", n_objects=1).policy_spec()

    def rows(n, action):
        labels = {h: torch.full((n,), min(action, k - 1)) for h, k in spec["heads"].items()}
        return TensorDict({"observation": torch.randn(n, spec["obs_dim"]), **labels}, batch_size=[n])

    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        cfg = load_config(["runtime=ray", "runtime.trainer_niceness=3", "train.batch_size=8"])
        actor = ray.remote(num_cpus=0)(_DatasetActor).remote(cfg.train, 0)
        for name, source, n, action in (("D_task", "optimal", 30, 0), ("D_task", "rollout", 20, 1), ("D_neg", "negative", 10, 2)):
            RemoteDataset(actor, name).extend(rows(n, action), source)
        trainer = ray.remote(num_cpus=0)(_TrainerActor).remote("task", spec, actor, 0, cfg, False)
        niceness = [ray.get(a.__ray_call__.remote(lambda self: os.nice(0))) for a in (trainer, actor)]
        # runtime.trainer_niceness, on top of the niceness Ray starts its workers at (itself above the caller's: a CI run
        # under `nice` starts them near the top, and the kernel caps niceness at 19)
        assert niceness[0] == min(niceness[1] + 3, 19), niceness
        assert ray.get(trainer.run_for.remote(0.5, 4))["steps"] > 0
    finally:
        ray.shutdown()


def test_actors_killed_mid_round_are_restarted_with_their_state_and_the_losses_counted(tmp_path):
    """One actor of each kind SIGKILLed in the middle of a round of a real Ray run: the run finishes its rounds, each
    restart is counted in metrics.csv, the counts go on from where they were, a trainer continues from the last
    checkpoint's steps, the dataset actor comes back with every row that checkpoint saved, and what the run writes
    stays readable."""
    import signal
    import threading
    import time

    import ray

    from tamp_ocp.config import build_expert, build_runtime
    from tamp_ocp.runtime.ray_runtime import ACTOR_KINDS

    cfg = load_config(["mode=train", "runtime=ray", "runtime.num_cpus=3", "runtime.round_s=8", "budget.minutes=null", "budget.iterations=4", "feedback=full",
                       "train.checkpoint_every_s=1"])
    domain, expert = build_expert(cfg)
    runtime = build_runtime(cfg, domain, expert, tmp_path)
    plan = {1: [("queue", "Q_task"), ("task_planner", 0), ("trainer", "motion")],  # killed 3 s into the round after round 1
            2: [("dataset", "D"), ("motion_planner", 0), ("rollout", 0)]}
    seen = {}

    def killer():
        for after, keys in plan.items():
            while runtime.iteration < after:
                time.sleep(0.1)
            time.sleep(3.0)
            seen[after] = {"saved": dict(runtime._saved["sizes"]), "steps": {k: s["steps"] for k, s in runtime._saved["trainers"].items()}}
            for key in keys:
                os.kill(runtime._pids[key], signal.SIGKILL)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        runtime.run(max_iterations=4, progress=False)
    finally:
        ray.shutdown()
    thread.join(timeout=1)
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [int(r["round"]) for r in rows] == [1, 2, 3, 4]
    last = rows[-1]
    assert {k: int(last[f"restarts_{k}"]) for k in ACTOR_KINDS} == {"task_planner": 1, "motion_planner": 1, "rollout": 1, "trainer": 1,
                                                                    "dataset": 1, "queue": 1}
    for key in ("supervised_steps", "plans_done", "rollouts"):  # restored counts never go back
        values = [int(r[key]) for r in rows]
        assert values == sorted(values), (key, values)
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["trainers"]["motion"]["steps"] > seen[1]["steps"]["motion"] > 0  # went on from the checkpoint, not from 0
    assert state["faults"]["restarts_dataset"] == 1
    for name in ("D_motion", "D_task"):  # every row the checkpoint before the dataset's death saved came back
        assert len(Dataset(name).load(tmp_path / "datasets")) >= seen[2]["saved"][name] > 0
    assert int(last["lost_rows"]) == sum(max(0, int(rows[1][n]) - seen[2]["saved"][n]) for n in ("D_motion", "D_task", "D_neg"))

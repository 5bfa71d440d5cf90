"""runtime=ray: real actors for the task planner, a motion planner, a structured-rollout worker and both
trainers, queue and dataset actors. Two rounds with full feedback fill D_motion, train, run structured rollouts
(from the second round, once there are weights; their steps labelled by the planner) and write metrics and a
checkpoint the evaluator can load; a resumed run continues from that checkpoint with every saved row and the
workers' counts."""

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tamp_ocp.data import Dataset

ROOT = Path(__file__).resolve().parents[1]


def ray_train(run_dir, *extra):
    return subprocess.run([sys.executable, "run.py", "mode=train", "runtime=ray", "runtime.num_cpus=3", "runtime.round_s=12",
                           "budget.minutes=null", "feedback=full", f"hydra.run.dir={run_dir}", *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ray_rounds_supervise_roll_out_train_checkpoint_and_resume(tmp_path):
    r = ray_train(tmp_path, "budget.iterations=2", "train.snapshot_every_s=1", "train.planner_labels=true", "train.lr_decay_start=0.0",
                  "train.planner_label_ties=planner", "train.planner_label_negatives=drop")
    assert r.returncode == 0, r.stderr[-3000:]
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert state["iteration"] == 2 and set(state["trainers"]) == {"task", "motion"}
    snapshots = sorted((tmp_path / "snapshots").glob("*.pt"))  # one per round (each longer than 1 s)
    assert [p.name for p in snapshots] == ["policy_it000001.pt", "policy_it000002.pt"]
    last = torch.load(snapshots[-1], weights_only=False)  # nothing trained between it and the final checkpoint
    for kind in ("task", "motion"):
        saved = state["trainers"][kind]["net"]
        assert all(torch.equal(saved[k], v) for k, v in last["trainers"][kind]["net"].items())
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [int(row["round"]) for row in rows] == [1, 2]
    # the trainer actors stepped round i of 2 at lr_scale(i / 2): 1, then half way down the cosine to 0.1
    assert [float(row["lr_scale"]) for row in rows] == pytest.approx([1.0, 0.55])
    assert state["trainers"]["task"]["optimizer"]["param_groups"][0]["lr"] == pytest.approx(0.55 * 2e-4)
    assert int(rows[0]["supervised_steps"]) > 0 and int(rows[0]["rollouts"]) == 0  # no weights yet in round 1
    assert int(rows[1]["rollouts"]) > 0
    saved = {name: len(Dataset(name).load(tmp_path / "datasets")) for name in ("D_task", "D_motion", "D_neg")}
    assert saved["D_motion"] > 0 and saved["D_task"] > 0
    steps = state["trainers"]["motion"]["steps"]
    counts = state["worker_counts"]  # the cumulative counts of round 2's metrics row, which a resumed run continues
    assert counts["motion"]["supervised_steps"] == int(rows[1]["supervised_steps"]) and counts["rollouts"]["rollouts"] == int(rows[1]["rollouts"])
    assert int(rows[0]["labelled_rows"]) == 0 < counts["rollouts"]["labelled_rows"] == int(rows[1]["labelled_rows"])  # every step of every episode

    r = ray_train(tmp_path, f"resume={tmp_path}", "budget.iterations=3", "train.planner_labels=true")
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"resumed from {tmp_path} at iteration 2" in r.stdout
    after = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert after["iteration"] == 3 and after["trainers"]["motion"]["steps"] > steps
    last = list(csv.DictReader(open(tmp_path / "metrics.csv")))[-1]
    assert int(last["round"]) == 3
    for kind, key in (("motion", "supervised_steps"), ("motion", "plans_done"), ("rollouts", "rollouts"), ("rollouts", "labelled_rows")):
        assert after["worker_counts"][kind][key] == int(last[key]) >= counts[kind][key]
    for name, n in saved.items():
        assert len(Dataset(name).load(tmp_path / "datasets")) >= n


def test_more_actors_than_cpus_is_refused_with_the_fix(tmp_path):
    r = subprocess.run([sys.executable, "run.py", "mode=train", "runtime=ray", "runtime.num_cpus=2", "feedback=full",
                        "runtime.motion_workers=2", f"hydra.run.dir={tmp_path}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "runtime.num_cpus=4" in r.stderr and "for 4 actors" in r.stderr
    r = subprocess.run([sys.executable, "run.py", "mode=train", "runtime=ray", "runtime.trainer_niceness=25", f"hydra.run.dir={tmp_path}"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "runtime.trainer_niceness" in r.stderr and "0–19" in r.stderr


def test_ray_final_fit_rounds_only_train(tmp_path):
    # one planning round, then a resume whose budget ends 12 s later with the final fit begun: every resumed round only
    # trains, the task net from its initial weights again (a first round's length on a loaded machine sets no phase)
    r = ray_train(tmp_path, "budget.iterations=1", "runtime.round_s=8")
    assert r.returncode == 0, r.stderr[-3000:]
    elapsed_s = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["elapsed_s"]
    r = ray_train(tmp_path, f"resume={tmp_path}", f"budget.minutes={(elapsed_s + 12) / 60:.4f}", "runtime.round_s=8",
                  f"train.final_fit_minutes={(elapsed_s + 11) / 60:.4f}", "train.final_fit_fresh_task=true")
    assert r.returncode == 0, r.stderr[-3000:]
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    phases = [int(row["fit_only"]) for row in rows]
    assert phases[0] == 0 and phases[-1] == 1 and phases == sorted(phases), phases
    planned = [row for row in rows if row["fit_only"] == "0"][-1]
    for row in rows[phases.index(1):]:  # no planner or rollout ran: the datasets and the planners' counts stay
        assert all(row[k] == planned[k] for k in ("supervised_steps", "plans_done", "D_motion", "D_task", "rollouts")), (row, planned)
    assert int(rows[-1]["steps_task"]) > int(planned["steps_task"]) and int(rows[-1]["steps_motion"]) > int(planned["steps_motion"])
    trainers = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["trainers"]
    adam_steps = {kind: {int(s["step"]) for s in trainers[kind]["optimizer"]["state"].values()} for kind in trainers}
    assert trainers["task"]["restarts"] == 1 and adam_steps["task"] == {int(rows[-1]["steps_task"]) - int(planned["steps_task"])}
    assert trainers["motion"]["restarts"] == 0 and adam_steps["motion"] == {int(rows[-1]["steps_motion"])}
    kept = list((tmp_path / "snapshots").glob("*.pt"))  # the task net as trained along, from before the restart
    assert len(kept) == 1 and torch.load(kept[0], weights_only=False)["iteration"] == phases.index(1)


def test_the_dataset_actor_samples_the_rollout_labels_of_d_task_as_the_inline_runtime():
    from tensordict import TensorDict

    from tamp_ocp.runtime.ray_runtime import _DatasetActor  # the actor's class, called in this process

    sets = _DatasetActor(seed=0)
    for source, label in (("optimal", 0), ("rollout", 1)):
        sets.extend("D_task", TensorDict({"label": torch.full((40,), label)}, batch_size=[40]), source)
    share = (sets.sample("D_task", 2000)["label"] == 1).float().mean().item()
    assert abs(share - 0.5) < 0.05  # the default mix weighs planner and rollout labels 1 : 1


def test_prefetched_batches_are_drawn_from_every_source():
    # a trainer's k batches come from one draw of k·n rows, which the dataset returns ordered by source
    import ray
    from tensordict import TensorDict

    from tamp_ocp.runtime.ray_runtime import RemoteDataset, _DatasetActor

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        actor = ray.remote(num_cpus=0)(_DatasetActor).remote(0)
        for source, label in (("optimal", 0), ("rollout", 1)):
            RemoteDataset(actor, "D_task").extend(TensorDict({"label": torch.full((40,), label)}, batch_size=[40]), source)
        d = RemoteDataset(actor, "D_task", prefetch=8)
        shares = [(d.sample(64)["label"] == 1).float().mean().item() for _ in range(8)]
        assert all(0.25 < s < 0.75 for s in shares), shares
    finally:
        ray.shutdown()


def test_a_localised_trainer_samples_a_copy_of_the_dataset_actors_rows():
    # the final fit's trainers: the actor's rows, source by source, in the trainer's own process; rows written to the
    # actor afterwards are not seen, and the copy trains
    import ray
    from tensordict import TensorDict

    from tamp_ocp.domains import make_domain
    from tamp_ocp.runtime.ray_runtime import RemoteDataset, _DatasetActor, _TrainerActor

    spec = make_domain("pick2d", n_objects=1).policy_spec()

    def rows(n, action):
        labels = {h: torch.full((n,), min(action, k - 1)) for h, k in spec["heads"].items()}
        return TensorDict({"observation": torch.randn(n, spec["obs_dim"]), **labels}, batch_size=[n])

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        actor = ray.remote(num_cpus=0)(_DatasetActor).remote(0)
        for name, source, n, action in (("D_task", "optimal", 30, 0), ("D_task", "rollout", 20, 1), ("D_neg", "negative", 10, 2)):
            RemoteDataset(actor, name).extend(rows(n, action), source)
        trainer = ray.remote(num_cpus=0)(_TrainerActor).remote("task", spec, actor, 8, 0, False, 1.0, niceness=3)
        niceness = [ray.get(a.__ray_call__.remote(lambda self: os.nice(0))) for a in (trainer, actor)]
        assert niceness[0] == niceness[1] + 3  # runtime.trainer_niceness, on top of the niceness Ray starts its workers at
        assert ray.get(trainer.sizes.remote()) == {"dataset": 50, "negatives": 10, "local": False}
        ray.get(trainer.localise.remote())
        RemoteDataset(actor, "D_task").extend(rows(5, 0), "optimal")
        time.sleep(1.1)  # longer than a RemoteDataset keeps a size it read
        assert ray.get(trainer.sizes.remote()) == {"dataset": 50, "negatives": 10, "local": True}
        assert ray.get(trainer.run_for.remote(0.5, 4))["steps"] > 0

        copy = RemoteDataset(actor, "D_task").local_copy(seed=3)  # the same rows and mix as the actor's set
        held = ray.get(actor.contents.remote("D_task"))[2]
        assert copy.mix == {"optimal": 1.0, "rollout": 1.0} and copy.sizes() == {"optimal": 35, "rollout": 20}
        for source, part in copy.rows().items():
            assert torch.equal(part["observation"], held[source]["observation"])
        share = (copy.sample(2000)["action"] == 1).float().mean().item()  # sampled by the mix, as the actor samples
        assert abs(share - 0.5) < 0.05
    finally:
        ray.shutdown()

"""``runtime=ray``: each worker type as Ray actors (counts from the config), the queues and datasets in their
own actors, policy weights broadcast through the object store. ``ray.address=auto`` joins a running cluster;
the default starts a local one with ``num_cpus``.

The actors run the same worker classes as the inline runtime; they see the queue and dataset actors through
small proxies with the same methods (push/pop/len, extend/sample/len). The driver runs rounds of
``round_s`` seconds: every actor works for the round, then the trainers' weights are put in the object store
once and sent to every motion planner, and the datasets and a checkpoint are saved.
"""

from __future__ import annotations

import io
import time
from dataclasses import asdict
from pathlib import Path

import ray
import torch

from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.runtime.inline import CHECKPOINT


class _QueueActor:
    def __init__(self, name: str, capacity: int):
        from tamp_ocp.workers import PriorityQueue

        self.q = PriorityQueue(name, capacity)

    def push(self, item, priority=0.0):
        self.q.push(item, priority)

    def pop(self):
        return self.q.pop()

    def size(self):
        return len(self.q)


class _DatasetActor:
    def __init__(self, seed: int):
        from tamp_ocp.data import Dataset

        self.sets = {"D_task": Dataset("D_task", seed=seed), "D_motion": Dataset("D_motion", seed=seed + 1),
                     "D_neg": Dataset("D_neg", mix={"negative": 1.0}, seed=seed + 2)}

    def extend(self, name, rows, source="optimal"):
        self.sets[name].extend(rows, source)

    def sample(self, name, n):
        return self.sets[name].sample(n)

    def size(self, name):
        return len(self.sets[name])

    def save(self, directory):
        for d in self.sets.values():
            d.save(directory)

    def load(self, directory):
        for d in self.sets.values():
            if (Path(directory) / d.name).exists():
                d.load(directory)


class RemoteQueue:
    """A queue actor seen through the PriorityQueue interface."""

    def __init__(self, handle):
        self.h = handle

    def push(self, item, priority=0.0):
        ray.get(self.h.push.remote(item, priority))

    def pop(self):
        return ray.get(self.h.pop.remote())

    def __len__(self):
        return ray.get(self.h.size.remote())


class RemoteDataset:
    def __init__(self, handle, name: str):
        self.h, self.name = handle, name

    def extend(self, rows, source="optimal"):
        ray.get(self.h.extend.remote(self.name, rows, source))

    def sample(self, n):
        return ray.get(self.h.sample.remote(self.name, n))

    def __len__(self):
        return ray.get(self.h.size.remote(self.name))


class _PlannerActor:
    """A TaskPlanner or a MotionPlanner (``kind``) inside an actor."""

    def __init__(self, kind: str, make_expert, p_new: float, queues: dict, datasets, seed: int, use_policy: bool, deviation_weight: float):
        torch.set_num_threads(1)
        from tamp_ocp.workers import MotionPlanner, ProblemSampler, TaskPlanner

        domain, expert = make_expert()
        self.domain, self.kind = domain, kind
        q_task, q_motion = RemoteQueue(queues["Q_task"]), RemoteQueue(queues["Q_motion"])
        if kind == "task":
            self.worker = TaskPlanner(domain, expert.planner, ProblemSampler(domain, q_task, p_new, seed), q_motion)
        else:
            self.worker = MotionPlanner(domain, expert, q_motion, q_task, RemoteDataset(datasets, "D_motion"), RemoteDataset(datasets, "D_task"),
                                        use_policy=use_policy, deviation_weight=deviation_weight)

    def set_motion_weights(self, weights):
        from tamp_ocp.policy import PolicySpec, motion_controls, motion_net_from_weights

        spec = PolicySpec(**self.domain.policy_spec())
        self.worker.motion_policy = motion_controls(spec, motion_net_from_weights(spec, weights))

    def run_for(self, seconds: float) -> dict:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if not self.worker.step() and self.kind == "motion" and len(self.worker.q_motion) == 0:
                time.sleep(0.05)  # nothing to refine yet
        return asdict(self.worker.stats) if self.kind == "motion" else {"plans": self.worker.plans}


class _TrainerActor:
    def __init__(self, kind: str, spec: dict, datasets, batch_size: int, seed: int, separate: bool):
        torch.set_num_threads(1)
        from tamp_ocp.policy import PolicySpec
        from tamp_ocp.workers import PolicyTrainer

        source = {"task": "D_task", "motion": "D_motion", "flat": "D_motion"}[kind]
        negatives = RemoteDataset(datasets, "D_neg") if kind == "task" else None
        self.trainer = PolicyTrainer(kind, PolicySpec(**spec), RemoteDataset(datasets, source), negatives, batch_size=batch_size,
                                     separate=separate, seed=seed)

    def run_for(self, seconds: float, steps_per_call: int) -> dict:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if len(self.trainer.dataset) == 0:
                time.sleep(0.2)
                continue
            self.trainer.step(steps_per_call)
        return {"steps": self.trainer.steps, "loss": self.trainer.last_loss}

    def weights(self):
        return self.trainer.weights()

    def state(self):
        t = self.trainer
        return {"net": t.net.state_dict(), "optimizer": t.optimizer.state_dict(), "version": t.version, "steps": t.steps}


class RayRuntime:
    def __init__(self, make_expert, domain, out_dir, policy: str = "hierarchical", feedback: str = "none", seed: int = 0,
                 motion_workers: int = 1, task_workers: int = 1, address: str | None = None, num_cpus: int | None = None,
                 round_s: float = 10.0, batch_size: int = 128, train_steps: int = 20, deviation_weight: float = 0.1,
                 separate_motion_nets: bool = False, p_new: float = 0.5):
        """``make_expert()`` → (domain, expert): a picklable factory each planner actor calls for its own copy."""
        if not ray.is_initialized():
            ray.init(address=address, num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.domain, self.policy, self.feedback, self.round_s, self.train_steps = domain, policy, feedback, round_s, train_steps
        spec = domain.policy_spec()
        self.spec = spec
        Q = ray.remote(num_cpus=0)(_QueueActor)
        self.queues = {"Q_task": Q.remote("Q_task", 10_000), "Q_motion": Q.remote("Q_motion", 10_000)}
        self.datasets = ray.remote(num_cpus=0)(_DatasetActor).remote(seed)
        use_policy = feedback in ("motion", "full") and policy == "hierarchical"
        P = ray.remote(num_cpus=1)(_PlannerActor)
        self.task_planners = [P.remote("task", make_expert, p_new, self.queues, self.datasets, seed + i, False, deviation_weight) for i in range(task_workers)]
        self.motion_planners = [P.remote("motion", make_expert, p_new, self.queues, self.datasets, seed + 100 + i, use_policy, deviation_weight)
                                for i in range(motion_workers)]
        T = ray.remote(num_cpus=0)(_TrainerActor)  # trainers share the CPUs with the planners
        kinds = ("task", "motion") if policy == "hierarchical" else ("flat",)
        self.trainers = {k: T.remote(k, spec, self.datasets, batch_size, seed, separate_motion_nets) for k in kinds}
        self.use_policy = use_policy
        self.iteration, self.elapsed_s = 0, 0.0

    def run(self, budget_s: float, progress: bool = True) -> dict:
        start = time.perf_counter()
        stats = {}
        while time.perf_counter() - start < budget_s:
            r = min(self.round_s, budget_s - (time.perf_counter() - start))
            calls = [a.run_for.remote(r) for a in self.task_planners + self.motion_planners]
            calls += [t.run_for.remote(r, self.train_steps) for t in self.trainers.values()]
            results = ray.get(calls)
            motion = results[len(self.task_planners):len(self.task_planners) + len(self.motion_planners)]
            if self.use_policy:
                ref = ray.put(ray.get(self.trainers["motion"].weights.remote()))  # once into the object store
                ray.get([m.set_motion_weights.remote(ref) for m in self.motion_planners])
            self.iteration += 1
            self.elapsed_s = time.perf_counter() - start
            steps = sum(m["supervised_steps"] for m in motion)
            stats = {"round": self.iteration, "elapsed_s": round(self.elapsed_s, 2), "supervised_steps": steps,
                     "supervision_steps_per_s": steps / self.elapsed_s, "plans_done": sum(m["plans_done"] for m in motion),
                     "D_motion": ray.get(self.datasets.size.remote("D_motion")), "D_task": ray.get(self.datasets.size.remote("D_task")),
                     **{f"steps_{k}": v["steps"] for k, v in zip(self.trainers, results[-len(self.trainers):])}}
            if progress:
                print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in stats.items()), flush=True)
            self.checkpoint()
        return stats

    def checkpoint(self) -> Path:
        ray.get(self.datasets.save.remote(str(self.out_dir / "datasets")))
        state = {"iteration": self.iteration, "elapsed_s": self.elapsed_s, "policy": self.policy, "feedback": self.feedback,
                 "spec": self.spec, "trainers": {k: ray.get(t.state.remote()) for k, t in self.trainers.items()}}
        buf = io.BytesIO()
        torch.save(state, buf)
        return atomic_write_bytes(self.out_dir / CHECKPOINT, buf.getvalue())

    def shutdown(self) -> None:
        ray.shutdown()

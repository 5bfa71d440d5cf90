"""``runtime=inline``: every worker in one process, round-robin, reproducible for a seed.

One iteration = TaskPlanner.step → MotionPlanner.step → (feedback task/full, every ``rollout_every`` iterations:
StructuredRollout.step) → each PolicyTrainer takes ``train_steps`` gradient steps → planners and rollouts receive
copies of the weights (as Ray would broadcast them).
Every ``checkpoint_every_s`` the datasets are saved, then ``checkpoint.pt`` is written atomically; a killed
run resumes from it with ``resume=RUN_DIR`` and loses no dataset row written before that checkpoint.
Metrics go to ``metrics.csv`` and TensorBoard (``tb/``).
"""

from __future__ import annotations

import copy
import io
import time
from dataclasses import asdict
from pathlib import Path

import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from tamp_ocp.data import CAPACITY, Dataset
from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.errors import CheckpointMismatch
from tamp_ocp.policy import PolicySpec, motion_controls, net_from_weights, spec_differences
from tamp_ocp.runtime.metrics import MetricsLog
from tamp_ocp.workers import (LEARNING_RATE, ROLLOUT_COUNTS, MotionPlanner, PlannerLabeller, PolicyTrainer, PriorityQueue, ProblemSampler,
                              TaskPlanner)

CHECKPOINT = "checkpoint.pt"
TASK_MIX = {"optimal": 1.0, "rollout": 1.0}  # D_task's default sampling weights: planner and structured-rollout labels


def make_datasets(task_mix: dict | None = None, seed: int = 0, capacity: int = CAPACITY) -> tuple[Dataset, Dataset, Dataset]:
    """D_task (sampled by ``task_mix``, default :data:`TASK_MIX`), D_motion and D_neg, ``capacity`` rows per source."""
    return (Dataset("D_task", capacity, task_mix or TASK_MIX, seed), Dataset("D_motion", capacity, seed=seed + 1),
            Dataset("D_neg", capacity, {"negative": 1.0}, seed + 2))


class InlineRuntime:
    def __init__(self, domain, expert, out_dir: str | Path, policy: str = "hierarchical", feedback: str = "none",
                 seed: int = 0, train_steps: int = 20, batch_size: int = 128, p_new: float = 0.5,
                 checkpoint_every_s: float = 60.0, deviation_weight: float = 0.1, separate_motion_nets: bool = False,
                 snapshot_every_s: float | None = None, temperature: float = 1.0, eta: float = 0.5, rollout_max_steps: int = 300,
                 random_task_feedback: bool = False, task_mix: dict[str, float] | None = None, rollout_every: int = 1,
                 negative_weight: float = 1.0, recovery_pushes: int = 0, hidden: dict | None = None, negative_blame: str = "choice",
                 lr: dict | None = None, planner_labels: bool = False, ema_decay: float | None = None,
                 shove_tolerance: float | None = None, q_task_ties: str = "oldest", dataset_capacity: int = CAPACITY,
                 planner_label_ties: str = "followed", free_rollouts: float = 0.0, task_members: int = 1, motion_members: int = 1):
        """``hidden``: {'task' | 'motion' | 'flat': hidden widths}; a network left out gets Appendix A's sizes.
        ``task_members``, ``motion_members``: the task and motion networks as ensembles of that many networks (1: one
        network; :class:`TaskPolicyNet`, :class:`MotionPolicyNet`).
        ``lr``: {'task' | 'motion' | 'flat': Adam learning rate}; a network left out gets Appendix A's 2e-4.
        ``planner_labels``: structured rollouts label D_task with the task planner's choices (:class:`PlannerLabeller`);
        ``planner_label_ties``: its ``ties``.
        ``ema_decay``: every trainer publishes a moving average of its weights (None: the last iterate; :class:`PolicyTrainer`).
        ``shove_tolerance``: structured rollouts push the state before a shove of more than this (m, the objects' travel
        with the fingers open) to Q_task (None: off; :class:`StructuredRollout`).
        ``free_rollouts``: the fraction of rollout episodes run as evaluation runs the policy, labelled by the planner
        only (:class:`StructuredRollout`; needs ``planner_labels``).
        ``q_task_ties``: Q_task serves equal priorities 'oldest' or 'newest' first (:class:`PriorityQueue`).
        ``dataset_capacity``: rows each dataset keeps per source (the oldest are overwritten)."""
        hidden, lr = hidden or {}, lr or {}
        self.domain, self.out_dir = domain, Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.policy, self.feedback, self.checkpoint_every_s = policy, feedback, checkpoint_every_s
        if rollout_every < 1:
            raise ValueError(f"rollout_every={rollout_every}: structured rollouts run every N ≥ 1 iterations")
        self.rollout_every = rollout_every
        self.train_steps = train_steps
        self.spec = PolicySpec(**domain.policy_spec())
        self.q_task, self.q_motion = PriorityQueue("Q_task", ties=q_task_ties), PriorityQueue("Q_motion")
        self.d_task, self.d_motion, self.d_neg = make_datasets(task_mix, seed, dataset_capacity)
        self.sampler = ProblemSampler(domain, self.q_task, p_new=p_new, seed=seed)
        self.task_planner = TaskPlanner(domain, expert.planner, self.sampler, self.q_motion)
        if policy == "hierarchical":
            self.trainers = {"task": PolicyTrainer("task", self.spec, self.d_task, self.d_neg, batch_size=batch_size, seed=seed,
                                                   negative_weight=negative_weight, negative_blame=negative_blame, hidden=hidden.get("task"),
                                                   lr=lr.get("task", LEARNING_RATE), ema_decay=ema_decay, members=task_members),
                             "motion": PolicyTrainer("motion", self.spec, self.d_motion, batch_size=batch_size, separate=separate_motion_nets, seed=seed,
                                                     hidden=hidden.get("motion"), lr=lr.get("motion", LEARNING_RATE), ema_decay=ema_decay,
                                                     members=motion_members)}
        else:
            self.trainers = {"flat": PolicyTrainer("flat", self.spec, self.d_motion, batch_size=batch_size, seed=seed, hidden=hidden.get("flat"),
                                                   lr=lr.get("flat", LEARNING_RATE), ema_decay=ema_decay)}
        use_policy = feedback in ("motion", "full") and policy == "hierarchical"
        self.motion_planner = MotionPlanner(domain, expert, self.q_motion, self.q_task, self.d_motion, self.d_task,
                                            use_policy=use_policy, deviation_weight=deviation_weight)
        self.rollouts = None
        if feedback in ("task", "full") and policy == "hierarchical":
            from tamp_ocp.envs import DomainEnv
            from tamp_ocp.workers import StructuredRollout

            self._rollout_task_net = copy.deepcopy(self.trainers["task"].net)
            self._rollout_motion_net = copy.deepcopy(self.trainers["motion"].net)
            motion = motion_controls(self.spec, self._rollout_motion_net)
            env = DomainEnv(domain, max_steps=rollout_max_steps, seed=seed + 7)
            labeller = PlannerLabeller(domain, expert.planner, env.atoms, self.spec.heads, ties=planner_label_ties) if planner_labels else None
            self.rollouts = StructuredRollout(domain, env, self._rollout_task_net, motion,
                                              self.q_task, self.d_task, self.d_neg, temperature, eta, rollout_max_steps,
                                              random_feedback=random_task_feedback, recovery_pushes=recovery_pushes, seed=seed,
                                              labeller=labeller, shove_tolerance=shove_tolerance, free_rollouts=free_rollouts)
        self.iteration, self.elapsed_s = 0, 0.0
        self.snapshot_every_s = snapshot_every_s
        self.metrics_log = MetricsLog(self.out_dir)

    # -- weights ---------------------------------------------------------------------------------------
    def _broadcast(self) -> None:
        if self.rollouts is not None:
            self._rollout_task_net.load_state_dict(self.trainers["task"].weights())
            self._rollout_motion_net.load_state_dict(self.trainers["motion"].weights())
        if "motion" in self.trainers and self.motion_planner.use_policy and self.trainers["motion"].steps > 0:
            self.motion_planner.motion_policy = motion_controls(self.spec, net_from_weights(self.spec, "motion", self.trainers["motion"].weights()))

    # -- checkpoints -----------------------------------------------------------------------------------
    def checkpoint(self) -> Path:
        for d in (self.d_task, self.d_motion, self.d_neg):
            d.save(self.out_dir / "datasets")
        state = {"iteration": self.iteration, "elapsed_s": self.elapsed_s, "policy": self.policy, "feedback": self.feedback,
                 "spec": asdict(self.spec), "stats": asdict(self.motion_planner.stats),
                 "trainers": {k: t.state() for k, t in self.trainers.items()},
                 "q_task": self.q_task.entries(), "sampler_rng": self.sampler.rng.bit_generator.state}
        if self.rollouts is not None:
            state["rollout_counts"] = self.rollouts.counts()
        buf = io.BytesIO()
        torch.save(state, buf)
        return atomic_write_bytes(self.out_dir / CHECKPOINT, buf.getvalue())

    def snapshot(self) -> Path:
        return write_snapshot(self.out_dir, self.iteration, self.elapsed_s, self.policy, asdict(self.spec),
                              {k: t.weights() for k, t in self.trainers.items()})

    def resume(self, run_dir: str | Path) -> None:
        run_dir = Path(run_dir)
        state = torch.load(run_dir / CHECKPOINT, weights_only=False)
        check_resumable(run_dir, state["spec"], asdict(self.spec))
        for d in (self.d_task, self.d_motion, self.d_neg):
            if d.is_saved_in(run_dir / "datasets"):
                d.load(run_dir / "datasets")
        for k, t in self.trainers.items():
            t.load_state(state["trainers"][k])
        for key, value in state["stats"].items():
            setattr(self.motion_planner.stats, key, value)
        if self.rollouts is not None:  # the counts go on (the labeller's plan cache starts empty)
            # checkpoints before 2026-12-17 named the rollout counters by attribute and kept the labeller's apart;
            # one from before any was saved resumes them from 0
            saved = {**state.get("rollout_counts", {}), **state.get("label_counts", {})}
            saved.update({column: saved[attr] for column, attr in ROLLOUT_COUNTS.items() if column not in saved and attr in saved})
            self.rollouts.restore_counts(saved)
        self.q_task.restore(state["q_task"])
        self.sampler.rng.bit_generator.state = state["sampler_rng"]
        self.iteration, self.elapsed_s = state["iteration"], state["elapsed_s"]
        self._broadcast()

    # -- metrics ---------------------------------------------------------------------------------------
    def metrics(self) -> dict:
        s = self.motion_planner.stats
        row = {"iteration": self.iteration, "elapsed_s": round(self.elapsed_s, 2), "D_task": len(self.d_task),
               "D_motion": len(self.d_motion), "D_neg": len(self.d_neg), "plans_done": s.plans_done, "plans_failed": s.plans_failed,
               "problems_abandoned": s.problems_abandoned,
               "refine_s_per_step": s.time_per_supervised_step, "Q_task": len(self.q_task),
               **(self.rollouts.counts() if self.rollouts else dict.fromkeys(ROLLOUT_COUNTS, 0)),
               # the planner's calls (the task planner's, the labeller's, the replans': one planner) answered from its cache
               "task_plan_cache_hits": getattr(self.task_planner.planner, "cache_hits", 0),
               "task_plan_calls": getattr(self.task_planner.planner, "calls", 0)}
        row.update({f"loss_{k}": t.last_loss for k, t in self.trainers.items()})
        return row

    # -- the loop --------------------------------------------------------------------------------------
    def run(self, budget_s: float | None = None, max_iterations: int | None = None, progress: bool = True) -> dict:
        start, last_ckpt = time.perf_counter() - self.elapsed_s, time.perf_counter()
        last_snapshot = last_ckpt
        cols = [TextColumn("[bold]train"), BarColumn(), TextColumn("{task.description}"), TimeElapsedColumn()]
        with Progress(*cols, disable=not progress) as bar:
            task = bar.add_task("", total=budget_s or max_iterations)
            while True:
                self.elapsed_s = time.perf_counter() - start
                if (budget_s is not None and self.elapsed_s >= budget_s) or (max_iterations is not None and self.iteration >= max_iterations):
                    break
                self.task_planner.step()
                self.motion_planner.step()
                if self.rollouts is not None and len(self.d_motion) and len(self.d_task) and self.iteration % self.rollout_every == 0:
                    self.rollouts.step()
                for t in self.trainers.values():
                    t.step(self.train_steps)
                self._broadcast()
                self.iteration += 1
                row = self.metrics()
                self.metrics_log.write(row)
                bar.update(task, completed=self.elapsed_s if budget_s else self.iteration,
                           description=f"it {self.iteration} D_motion {row['D_motion']} D_task {row['D_task']} "
                                       f"refine {row['refine_s_per_step'] * 1000:.0f} ms/step")
                if self.snapshot_every_s and time.perf_counter() - last_snapshot >= self.snapshot_every_s:
                    self.snapshot()
                    last_snapshot = time.perf_counter()
                if time.perf_counter() - last_ckpt >= self.checkpoint_every_s:
                    self.checkpoint()
                    last_ckpt = time.perf_counter()
        self.checkpoint()
        self.metrics_log.close()
        if self.rollouts is not None:
            self.rollouts.shutdown()
        return self.metrics()


def write_policy_file(path, policy: str, spec: dict, nets: dict, **extra) -> Path:
    """Policy weights alone (``nets``: trainer kind → state dict) and ``extra`` entries, atomically at ``path``;
    ``mode=eval`` and ``bench accel`` read such a file as a checkpoint."""
    state = {**extra, "policy": policy, "spec": spec, "trainers": {k: {"net": net} for k, net in nets.items()}}
    buf = io.BytesIO()
    torch.save(state, buf)
    return atomic_write_bytes(path, buf.getvalue())


def write_snapshot(out_dir, iteration: int, elapsed_s: float, policy: str, spec: dict, nets: dict) -> Path:
    """The policy weights at this point of training, at ``snapshots/policy_it<iteration>.pt``."""
    return write_policy_file(Path(out_dir) / "snapshots" / f"policy_it{iteration:06d}.pt", policy, spec, nets,
                             iteration=iteration, elapsed_s=elapsed_s)


def check_resumable(run_dir, saved_spec: dict, spec: dict) -> None:
    """Raise :class:`CheckpointMismatch` naming the fields when the run at ``run_dir`` was trained with another policy
    spec than ``spec`` (its weights would not load, or would read other inputs)."""
    differ = spec_differences(saved_spec, spec)
    if differ:
        raise CheckpointMismatch(f"{run_dir} was trained with another policy spec than this code builds: {', '.join(differ)} differ")

"""``runtime=inline``: every worker in one process, round-robin, reproducible for a seed.

One iteration = TaskPlanner.step → MotionPlanner.step → (feedback task/full, every ``rollout_every`` iterations:
StructuredRollout.step) → (``part2=online``: Part2Online.step, the labeller and Algorithm 5) → each PolicyTrainer
takes ``train_steps`` gradient steps → planners and rollouts receive
copies of the weights (as Ray would broadcast them).
Every ``checkpoint_every_s`` the datasets are saved, the newest structured rollout goes to ``rollouts/latest`` (for
``python -m viz RUN``), then ``checkpoint.pt`` is written atomically; a killed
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

from tamp_ocp.data import Dataset
from tamp_ocp.errors import CheckpointMismatch
from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.policy import PolicySpec, motion_controls, net_from_weights, spec_differences
from tamp_ocp.runtime.checkpoints import PeriodicSaves, load_checkpoint
from tamp_ocp.runtime.metrics import MetricsLog
from tamp_ocp.workers import (
    ORIGIN_COUNTS,
    ROLLOUT_COUNTS,
    MotionPlanner,
    PlannerLabeller,
    PolicyTrainer,
    PriorityQueue,
    ProblemSampler,
    TaskPlanner,
    labelled_problems,
    make_part2,
)
from tamp_ocp.workers.part2 import LATEST, episode_rollout, save_rollouts

CHECKPOINT = "checkpoint.pt"
LATEST_KEPT = 5  # RUN/rollouts/latest keeps the newest structured rollouts of this many checkpoints


def make_datasets(train, seed: int = 0) -> tuple[Dataset, Dataset, Dataset]:
    """D_task (sampled by ``train.task_mix``), D_motion and D_neg, ``train.dataset_capacity`` rows per source
    (``train``: a :class:`~tamp_ocp.schema.TrainConfig`)."""
    capacity = train.dataset_capacity
    return (Dataset("D_task", capacity, dict(train.task_mix), seed), Dataset("D_motion", capacity, seed=seed + 1),
            Dataset("D_neg", capacity, {"negative": 1.0}, seed + 2))


def make_trainers(cfg, spec: PolicySpec, datasets: tuple, domain, seed: int) -> dict:
    """One :class:`PolicyTrainer` per network of ``cfg.policy`` on its datasets (D_task, D_motion, D_neg)."""
    d_task, d_motion, d_neg = datasets
    separate = cfg.policy.separate(domain)
    sources = {"task": (d_task, d_neg), "motion": (d_motion, None), "flat": (d_motion, None)}
    return {k: PolicyTrainer(k, spec, *sources[k], cfg=cfg, separate=separate and k == "motion", seed=seed) for k in cfg.policy.kinds()}


def make_labeller(cfg, domain, planner, env, spec: PolicySpec):
    """The structured rollouts' :class:`PlannerLabeller` with ``train.extensions.planner_labels``, else None."""
    extensions = cfg.train.extensions
    return PlannerLabeller(domain, planner, env.atoms, spec.heads, ties=extensions.planner_label_ties) if extensions.planner_labels else None


class InlineRuntime:
    def __init__(self, domain, expert, out_dir: str | Path, cfg):
        """``cfg``: the run's :class:`~tamp_ocp.schema.Config`; what each part reads is said where it is built
        (the trainers: :class:`PolicyTrainer`, the rollouts: :class:`StructuredRollout`, …)."""
        self.domain, self.out_dir, self.cfg = domain, Path(out_dir), cfg
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.policy, self.feedback, self.checkpoint_every_s = cfg.policy.name, cfg.feedback.name, cfg.train.checkpoint_every_s
        self.rollout_every, self.train_steps = cfg.runtime.rollout_every, cfg.train.steps_per_iteration
        self.spec = PolicySpec(**domain.policy_spec())
        self.q_task, self.q_motion = PriorityQueue("Q_task", ties=cfg.train.extensions.q_task_ties), PriorityQueue("Q_motion")
        self.d_task, self.d_motion, self.d_neg = make_datasets(cfg.train, cfg.seed)
        self.q_prob = PriorityQueue("Q_prob") if cfg.part2.online else None
        self.part2 = make_part2(domain, cfg, self.spec.obs_scale, self.out_dir, self.q_prob, cfg.seed)
        self.sampler = ProblemSampler(domain, self.q_task, p_new=cfg.train.p_new, seed=cfg.seed, labelled=labelled_problems(domain, cfg.part2),
                                      q_prob=self.q_prob)
        self.task_planner = TaskPlanner(domain, expert.planner, self.sampler, self.q_motion)
        self.trainers = make_trainers(cfg, self.spec, (self.d_task, self.d_motion, self.d_neg), domain, cfg.seed)
        self.motion_planner = MotionPlanner(domain, expert, self.q_motion, self.q_task, self.d_motion, self.d_task, cfg, cfg.seed)
        self.rollouts = None
        if cfg.structured_rollouts:
            from tamp_ocp.envs import DomainEnv
            from tamp_ocp.workers import StructuredRollout

            self._rollout_task_net = copy.deepcopy(self.trainers["task"].net)
            self._rollout_motion_net = copy.deepcopy(self.trainers["motion"].net)
            motion = motion_controls(self.spec, self._rollout_motion_net)
            env = DomainEnv(domain, max_steps=cfg.rollouts.max_steps, seed=cfg.seed + 7)
            sinks = (self.q_task, self.d_task, self.d_neg) + ((self.part2.q_roll,) if self.part2 else ())
            self.rollouts = StructuredRollout(domain, env, self._rollout_task_net, motion, sinks, cfg,
                                              labeller=make_labeller(cfg, domain, expert.planner, env, self.spec), seed=cfg.seed)
        self.iteration, self.elapsed_s = 0, 0.0
        self.snapshot_every_s = cfg.train.snapshot_every_s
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
        if self.rollouts is not None and self.rollouts.last_episode is not None:  # for the viewer of the run (python -m viz RUN)
            latest = episode_rollout(self.rollouts.last_episode, self.rollouts.episodes + self.rollouts.free_episodes)
            save_rollouts(self.out_dir / "rollouts" / LATEST, self.domain, [latest], LATEST_KEPT)
        state = {"iteration": self.iteration, "elapsed_s": self.elapsed_s, "policy": self.policy, "feedback": self.feedback,
                 "spec": asdict(self.spec), "stats": asdict(self.motion_planner.stats),
                 "trainers": {k: t.state() for k, t in self.trainers.items()},
                 "q_task": self.q_task.entries(), "sampler_rng": self.sampler.rng.bit_generator.state}
        if self.rollouts is not None:
            state["rollout_counts"] = self.rollouts.counts()
        if self.part2 is not None:
            state["part2"] = self.part2.state()
        buf = io.BytesIO()
        torch.save(state, buf)
        return atomic_write_bytes(self.out_dir / CHECKPOINT, buf.getvalue())

    def snapshot(self) -> Path:
        return write_snapshot(self.out_dir, self.iteration, self.elapsed_s, self.policy, asdict(self.spec),
                              {k: t.weights() for k, t in self.trainers.items()})

    def resume(self, run_dir: str | Path) -> None:
        run_dir = Path(run_dir)
        state = load_checkpoint(run_dir / CHECKPOINT)
        check_resumable(run_dir, state["spec"], asdict(self.spec))
        for d in (self.d_task, self.d_motion, self.d_neg):
            if d.is_saved_in(run_dir / "datasets"):
                d.load(run_dir / "datasets", obs_dim=self.spec.obs_dim)  # a damaged or foreign folder: DatasetError
        for k, t in self.trainers.items():
            t.load_state(state["trainers"][k])
        for key, value in state["stats"].items():
            setattr(self.motion_planner.stats, key, value)
        if self.rollouts is not None:  # the counts go on (the labeller's plan cache starts empty; a run without rollouts had none)
            self.rollouts.restore_counts(state.get("rollout_counts", {}))
        self.q_task.restore(state["q_task"])
        if self.part2 is not None and "part2" in state:
            self.part2.load_state(state["part2"], run_dir)
        self.sampler.rng.bit_generator.state = state["sampler_rng"]
        self.iteration, self.elapsed_s = state["iteration"], state["elapsed_s"]
        self._broadcast()

    # -- metrics ---------------------------------------------------------------------------------------
    def metrics(self) -> dict:
        s = self.motion_planner.stats
        row = {"iteration": self.iteration, "elapsed_s": round(self.elapsed_s, 2), "D_task": len(self.d_task),
               "D_motion": len(self.d_motion), "D_neg": len(self.d_neg), "plans_done": s.plans_done, "plans_failed": s.plans_failed,
               "problems_abandoned": s.problems_abandoned, "unstable_problems": s.unstable_problems, "cold_fallbacks": s.cold_fallbacks,
               **{k: getattr(s, k) for k in ORIGIN_COUNTS},
               "refine_s_per_step": s.time_per_supervised_step, "Q_task": len(self.q_task),
               **(self.rollouts.counts() if self.rollouts else dict.fromkeys(ROLLOUT_COUNTS, 0)),
               # the planner's calls (the task planner's, the labeller's, the replans': one planner) answered from its cache
               "task_plan_cache_hits": getattr(self.task_planner.planner, "cache_hits", 0),
               "task_plan_calls": getattr(self.task_planner.planner, "calls", 0)}
        row.update({f"loss_{k}": t.last_loss for k, t in self.trainers.items()})
        if self.part2 is not None:
            row.update(self.part2.counts())
        return row

    # -- the loop --------------------------------------------------------------------------------------
    def run(self, budget_s: float | None = None, max_iterations: int | None = None, progress: bool = True) -> dict:
        start, saves = time.perf_counter() - self.elapsed_s, PeriodicSaves(self.checkpoint_every_s, self.snapshot_every_s)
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
                if self.part2 is not None:
                    self.part2.step()
                for t in self.trainers.values():
                    t.step(self.train_steps)
                self._broadcast()
                self.iteration += 1
                self.elapsed_s = time.perf_counter() - start  # what a snapshot or checkpoint of this iteration records
                row = self.metrics()
                self.metrics_log.write(row)
                bar.update(task, completed=self.elapsed_s if budget_s else self.iteration,
                           description=f"it {self.iteration} D_motion {row['D_motion']} D_task {row['D_task']} "
                                       f"refine {row['refine_s_per_step'] * 1000:.0f} ms/step")
                saves.after_step(self)
        self.checkpoint()
        self.metrics_log.close()
        if self.rollouts is not None:
            self.rollouts.shutdown()
        return self.metrics()

    def shutdown(self) -> None:
        """Nothing is left running once :meth:`run` returns (it stops the rollouts' collector); the Ray runtime's
        stops its cluster."""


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

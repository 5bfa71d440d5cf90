"""``policy=ppo``: the report's PPO baseline (§1.4.3) in TorchRL, under the same wall budget, success test and metrics
as the learned policies.

One iteration = a TorchRL ``Collector`` gathers ``policy.ppo.steps`` control steps from each of ``policy.ppo.envs``
:class:`~tamp_ocp.envs.DomainEnv` copies (TorchRL's ``ParallelEnv`` when more than one; random problems, the domain's
episode length ``rollouts.max_steps``) with the Gaussian policy → GAE (γ, λ) on the critic → ``epochs`` passes of
``ClipPPOLoss`` over shuffled minibatches, Adam, the gradient norm clipped. The reward is the env's: the decrease of
the summed object–goal distance. The episodes that ended in a batch give the metrics: how many reached the domain's
success test, and the distance left at their end (m), read from their last ``configuration`` rebuilt in the simulator.

``checkpoint.pt`` holds the actor as ``trainers.ppo.net`` (what ``mode=eval`` runs, taking the Gaussian's mean), the
critic, the optimiser and the counts; a killed run resumes from it (``resume=RUN``), with new episodes."""

from __future__ import annotations

import functools
import io
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.policy import PolicySpec
from tamp_ocp.policy.ppo import ppo_actor, ppo_critic
from tamp_ocp.runtime.checkpoints import PeriodicSaves, load_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, check_resumable, write_snapshot
from tamp_ocp.runtime.metrics import MetricsLog

COUNTS = ("frames", "episodes", "episode_successes", "updates")


def make_env(domain_options: dict, max_steps: int, seed: int):
    """One :class:`DomainEnv` on a fresh domain (picklable, for ParallelEnv's workers)."""
    from tamp_ocp.domains import make_domain
    from tamp_ocp.envs import DomainEnv

    return DomainEnv(make_domain(**domain_options), max_steps=max_steps, seed=seed)


class PPORuntime:
    def __init__(self, domain, out_dir: str | Path, cfg):
        """``cfg``: the run's :class:`~tamp_ocp.schema.Config` (``cfg.policy.ppo``, ``cfg.rollouts.max_steps``,
        ``cfg.train`` checkpoint and snapshot periods, ``cfg.seed``)."""
        from torchrl.collectors import Collector
        from torchrl.envs import ParallelEnv
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        self.domain, self.out_dir, self.cfg, p = domain, Path(out_dir), cfg, cfg.policy.ppo
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.policy, self.feedback = "ppo", "none"
        self.spec = PolicySpec(**domain.policy_spec())
        torch.manual_seed(cfg.seed)
        self.actor, self.critic = ppo_actor(self.spec, tuple(p.hidden)), ppo_critic(self.spec, tuple(p.hidden))
        factory = functools.partial(make_env, asdict(cfg.domain), cfg.rollouts.max_steps)
        if p.envs == 1:
            self.env = factory(cfg.seed + 11)
        else:
            self.env = ParallelEnv(p.envs, [functools.partial(factory, cfg.seed + 11 + i) for i in range(p.envs)])
        self.collector = Collector(self.env, self.actor, frames_per_batch=p.steps * p.envs, total_frames=-1)
        self._batches = iter(self.collector)
        self.gae = GAE(gamma=p.gamma, lmbda=p.lmbda, value_network=self.critic, average_gae=False)
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=p.clip, entropy_coeff=p.entropy_coef, critic_coeff=p.value_coef,
                                loss_critic_type="l2", normalize_advantage=True)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=p.lr)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.sim = domain.make_sim()  # rebuilds an episode's last state for its remaining distance
        self.iteration, self.elapsed_s = 0, 0.0
        self.counts = dict.fromkeys(COUNTS, 0)
        self.last = {"batch_success_rate": float("nan"), "batch_distance_m": float("nan"), "loss_objective": float("nan"),
                     "loss_critic": float("nan")}
        self.checkpoint_every_s, self.snapshot_every_s = cfg.train.checkpoint_every_s, cfg.train.snapshot_every_s
        self.metrics_log = MetricsLog(self.out_dir)

    # -- one update --------------------------------------------------------------------------------------
    def _episode_ends(self, batch) -> tuple[int, int, float]:
        """(episodes ended, of them successes, their mean remaining distance (m)) in a collected batch."""
        flat = batch.reshape(-1)
        ended = flat["next", "done"].view(-1)
        if not ended.any():
            return 0, 0, float("nan")
        success = flat["next", "terminated"].view(-1)[ended]
        distances = []
        for conf, goal in zip(flat["next", "configuration"][ended], flat["goal"][ended]):
            state = self.domain.reset(self.sim, self.domain.problem_from_configuration(conf.numpy(), goal.numpy()))
            distances.append(float(np.mean(self.domain.goal_distances(state))))
        return int(ended.sum()), int(success.sum()), float(np.mean(distances))

    def step(self) -> None:
        p = self.cfg.policy.ppo
        batch = next(self._batches)
        ended, succeeded, distance = self._episode_ends(batch)
        with torch.no_grad():
            self.gae(batch)
        flat = batch.reshape(-1)
        for _ in range(p.epochs):
            order = torch.randperm(len(flat), generator=self.generator)
            for i in range(0, len(flat), p.minibatch):
                losses = self.loss(flat[order[i:i + p.minibatch]])
                total = losses["loss_objective"] + losses["loss_critic"] + losses.get("loss_entropy", torch.zeros(()))
                self.optimizer.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), p.max_grad_norm)
                self.optimizer.step()
                self.counts["updates"] += 1
        self.counts["frames"] += len(flat)
        self.counts["episodes"] += ended
        self.counts["episode_successes"] += succeeded
        self.last = {"batch_success_rate": succeeded / ended if ended else float("nan"), "batch_distance_m": distance,
                     "loss_objective": float(losses["loss_objective"].detach()), "loss_critic": float(losses["loss_critic"].detach())}
        self.collector.update_policy_weights_()
        self.iteration += 1

    # -- the loop ----------------------------------------------------------------------------------------
    def metrics(self) -> dict:
        return {"iteration": self.iteration, "elapsed_s": round(self.elapsed_s, 2), **self.counts, **self.last}

    def run(self, budget_s: float | None = None, max_iterations: int | None = None, progress: bool = True) -> dict:
        start, saves = time.perf_counter() - self.elapsed_s, PeriodicSaves(self.checkpoint_every_s, self.snapshot_every_s)
        cols = [TextColumn("[bold]ppo"), BarColumn(), TextColumn("{task.description}"), TimeElapsedColumn()]
        with Progress(*cols, disable=not progress) as bar:
            task = bar.add_task("", total=budget_s or max_iterations)
            while not ((budget_s is not None and self.elapsed_s >= budget_s) or (max_iterations is not None and self.iteration >= max_iterations)):
                self.step()
                self.elapsed_s = time.perf_counter() - start
                row = self.metrics()
                self.metrics_log.write(row)
                bar.update(task, completed=self.elapsed_s if budget_s else self.iteration,
                           description=f"it {self.iteration} frames {row['frames']} episodes {row['episodes']} "
                                       f"succeeded {row['episode_successes']}")
                saves.after_step(self)
        self.checkpoint()
        self.metrics_log.close()
        return self.metrics()

    # -- checkpoints -------------------------------------------------------------------------------------
    def checkpoint(self) -> Path:
        state = {"iteration": self.iteration, "elapsed_s": self.elapsed_s, "policy": self.policy, "feedback": self.feedback,
                 "spec": asdict(self.spec), "counts": dict(self.counts),
                 "trainers": {"ppo": {"net": self.actor.state_dict(), "critic": self.critic.state_dict(),
                                      "optimizer": self.optimizer.state_dict(), "steps": self.counts["updates"]}}}
        buf = io.BytesIO()
        torch.save(state, buf)
        return atomic_write_bytes(self.out_dir / CHECKPOINT, buf.getvalue())

    def snapshot(self) -> Path:
        return write_snapshot(self.out_dir, self.iteration, self.elapsed_s, self.policy, asdict(self.spec), {"ppo": self.actor.state_dict()})

    def resume(self, run_dir: str | Path) -> None:
        run_dir = Path(run_dir)
        state = load_checkpoint(run_dir / CHECKPOINT)
        check_resumable(run_dir, state["spec"], asdict(self.spec))
        saved = state["trainers"]["ppo"]
        self.actor.load_state_dict(saved["net"])
        self.critic.load_state_dict(saved["critic"])
        self.optimizer.load_state_dict(saved["optimizer"])
        self.counts.update(state["counts"])
        self.iteration, self.elapsed_s = state["iteration"], state["elapsed_s"]
        self.collector.update_policy_weights_()

    def shutdown(self) -> None:
        self.collector.shutdown()
        if not self.env.is_closed:
            self.env.close()

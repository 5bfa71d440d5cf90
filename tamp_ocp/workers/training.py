"""Algorithm 1: a PolicyTrainer per network samples its dataset, takes gradient steps (Adam, learning rate
2e-4, L2 regularisation as weight decay: Appendix A) and publishes its weights with a version number."""

from __future__ import annotations

import torch
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from tamp_ocp.errors import CheckpointMismatch
from tamp_ocp.policy import AffineSelection, FlatPolicyNet, MotionPolicyNet, PolicySpec, TaskPolicyNet, motion_controls, motion_loss, negative_loss, task_loss

WEIGHT_DECAY = 1e-4  # Appendix A's L2 regularisation, as Adam's weight decay


class PolicyTrainer:
    """``kind``: 'task' (D_task, plus D_neg negatives), 'motion' (D_motion) or 'flat' (D_motion); ``cfg``: the run's
    :class:`~tamp_ocp.schema.Config`, of which the trainer reads ``policy`` (the network's widths, learning rate and
    ensemble size) and ``train`` (batch size, the negatives' weight, the extensions below); ``separate``: one stage-2
    net per action (motion only).

    ``train.negative_weight`` scales the D_neg term of the task loss against the cross-entropy on D_task;
    ``train.extensions.negative_blame`` lowers the whole rejected choice ('choice') or only the heads it is blamed
    on ('culprit', :func:`tamp_ocp.policy.culprit_heads`).

    ``train.extensions.ema_decay`` (in [0, 1), None: off) keeps an exponential moving average of the weights (Polyak
    averaging, ``torch.optim.swa_utils``): after every step ``w̄ ← d·w̄ + (1 − d)·w``. The average is what
    :meth:`weights` publishes and a checkpoint's policy reads (:func:`published_weights`); the optimiser keeps
    stepping the raw weights. Not in the report: constant-rate Adam leaves the last iterate wherever the minibatch
    noise put it."""

    def __init__(self, kind: str, spec: PolicySpec, dataset, negatives=None, *, cfg, separate: bool = False, seed: int = 0):
        if kind not in ("task", "motion", "flat"):
            raise ValueError(kind)
        extensions = cfg.train.extensions
        self.negative_blame, ema_decay = extensions.negative_blame, extensions.ema_decay
        torch.manual_seed(seed)
        self.kind, self.spec, self.dataset, self.negatives, self.batch_size = kind, spec, dataset, negatives, cfg.train.batch_size
        self.negative_weight = cfg.train.negative_weight
        if kind == "motion":
            self.stage1 = AffineSelection(spec)
        self.lr = cfg.policy.lr(kind)
        hidden = cfg.policy.hidden(kind)
        if kind == "task":
            self.net = TaskPolicyNet(spec, hidden, members=cfg.policy.members(kind))
        elif kind == "motion":
            self.net = MotionPolicyNet(spec, hidden, separate=separate, members=cfg.policy.members(kind))
        else:
            self.net = FlatPolicyNet(spec, hidden)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=self.lr, weight_decay=WEIGHT_DECAY)
        self.averaged = None if ema_decay is None else AveragedModel(self.net, multi_avg_fn=get_ema_multi_avg_fn(ema_decay), use_buffers=True)
        self.version = 0
        self.steps = 0
        self.last_loss = float("nan")

    def _over_members(self, loss_fn, observation: torch.Tensor, *per_row: dict | None) -> torch.Tensor:
        """A task-net loss (a batch mean) over every member at once, each member on its own logits: the members'
        logits as K·B rows, the rows' labels tiled K times. The mean over members, so that one member is the single
        net; the members share no weights, and Adam's steps do not see the 1/K on each member's gradient (but for
        the weight decay, which acts K times as strongly)."""
        logits = self.net.member_logits(observation)
        k = logits[0].shape[0]
        rows = tuple(lg.reshape(-1, lg.shape[-1]) for lg in logits)
        tiled = [None if d is None else {h: v.repeat(k) for h, v in d.items()} for d in per_row]
        return loss_fn(self.spec, rows, *tiled)

    def loss(self, batch) -> torch.Tensor:
        labels = {h: batch[h] for h in self.spec.heads}
        if self.kind == "task":
            loss = self._over_members(task_loss, batch["observation"], labels)
            if self.negatives is not None and self.negative_weight > 0 and len(self.negatives):
                neg = self.negatives.sample(self.batch_size)
                rejected = {h: neg[h] for h in self.spec.heads}
                culprit = None
                if self.negative_blame == "culprit" and "action_culprit" in neg.keys():
                    culprit = {h: neg[f"{h}_culprit"] for h in self.spec.heads}
                    # rows written before negatives named their culprits read back as all zeros: blame the whole choice
                    unnamed = sum(culprit.values()) == 0
                    culprit = {h: torch.where(unnamed, torch.ones_like(c), c) for h, c in culprit.items()}
                loss = loss + self.negative_weight * self._over_members(negative_loss, neg["observation"], rejected, culprit)
            return loss
        if self.kind == "motion":
            params = self.stage1(batch["observation"], labels)
            predicted = self.net.member_controls(batch["observation"], labels["action"], params)  # (K, B, control_dim)
            return motion_loss(predicted, batch["control"].expand_as(predicted))  # each member on its own error, as _over_members
        return motion_loss(self.net(batch["observation"]), batch["control"])

    def step(self, n_steps: int = 1) -> float:
        if len(self.dataset) == 0:
            return float("nan")
        for _ in range(n_steps):
            batch = self.dataset.sample(self.batch_size)
            self.optimizer.zero_grad()
            loss = self.loss(batch)
            loss.backward()
            self.optimizer.step()
            if self.averaged is not None:
                self.averaged.update_parameters(self.net)
            self.steps += 1
            self.last_loss = float(loss.detach())
        self.version += 1
        return self.last_loss

    @property
    def policy_net(self) -> torch.nn.Module:
        """The network the trainer publishes: the moving average with ``ema_decay``, else the trained one."""
        return self.net if self.averaged is None else self.averaged.module

    def state(self) -> dict:
        """Weights, optimiser state and counters, for a checkpoint ("averaged": the moving average's weights)."""
        state = {"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict(), "version": self.version, "steps": self.steps}
        if self.averaged is not None:
            state["averaged"] = self.averaged.module.state_dict()
            state["n_averaged"] = int(self.averaged.n_averaged)
        return state

    def load_state(self, state: dict) -> None:
        saved, built = ({k: tuple(v.shape) for k, v in d.items()} for d in (state["net"], self.net.state_dict()))
        if saved != built:
            keys = f"policy.{self.kind}_hidden" + (f", policy.{self.kind}_members" if self.kind != "flat" else "")
            keys += ", policy.separate_motion_nets" if self.kind == "motion" else ""
            raise CheckpointMismatch(f"the checkpoint's {self.kind} network has other layers than this config builds ({keys}): "
                                     "resume with the run's own policy settings")
        self.net.load_state_dict(state["net"])
        if self.averaged is not None:
            # a checkpoint written without an average starts one from its weights
            self.averaged.module.load_state_dict(state.get("averaged", state["net"]))
            self.averaged.n_averaged.fill_(int(state.get("n_averaged", 1)))
        self.optimizer.load_state_dict(state["optimizer"])
        for group in self.optimizer.param_groups:  # the saved groups carry the old run's rate: the one configured now wins
            group["lr"] = self.lr
        self.version, self.steps = state["version"], state["steps"]

    def weights(self) -> dict:
        """The published weights (:attr:`policy_net`), detached copies."""
        return {k: v.detach().clone() for k, v in self.policy_net.state_dict().items()}

    def motion_policy(self):
        """Callable (obs (B, d), labels) → controls for the motion planner's rollouts (motion kind only)."""
        return motion_controls(self.spec, self.policy_net)


def published_weights(trainer_state: dict) -> dict:
    """The policy weights in a :meth:`PolicyTrainer.state` (a checkpoint's ``trainers[kind]``): the moving average
    where the trainer kept one, else the trained weights."""
    return trainer_state.get("averaged", trainer_state["net"])

"""Losses of the report (Appendix A): task heads — cross-entropy summed over the heads an action uses; negative
examples (D_neg) — lower the likelihood of the rejected choice (or of the heads it is blamed on); motion — L2."""

from __future__ import annotations

import torch
from torch.nn import functional as F

from tamp_ocp.policy.heads import head_logits
from tamp_ocp.policy.spec import PolicySpec


def head_mask(spec: PolicySpec, action: torch.Tensor) -> dict[str, torch.Tensor]:
    """(B,) float mask per head: 1 where the labelled action uses that head (the action head always)."""
    masks = {"action": torch.ones_like(action, dtype=torch.float32)}
    for head in list(spec.heads)[1:]:
        used = torch.tensor([head in spec.uses[a] for a in spec.actions], dtype=torch.float32, device=action.device)
        masks[head] = used[action.long()]
    return masks


def task_loss(spec: PolicySpec, logits: tuple[torch.Tensor, ...], labels: dict[str, torch.Tensor]) -> torch.Tensor:
    """Mean over the batch of Σ_heads mask · CE(logits_h, label_h); ``logits`` are the network's raw outputs
    (conditioned heads at the labelled row: teacher forcing)."""
    masks = head_mask(spec, labels["action"])
    total = 0.0
    for (head, _), lg in zip(spec.heads.items(), head_logits(spec, logits, labels)):
        total = total + masks[head] * F.cross_entropy(lg, labels[head].long(), reduction="none")
    return total.mean()


def log_likelihood(spec: PolicySpec, logits: tuple[torch.Tensor, ...], labels: dict[str, torch.Tensor],
                   culprit: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
    """(B,) log-probability of the whole choice (product over the heads the action uses), from raw logits; with
    ``culprit`` ({head: (B,) 0/1}) over those heads only."""
    masks = head_mask(spec, labels["action"])
    if culprit is not None:
        masks = {h: m * culprit[h].to(m.dtype) for h, m in masks.items()}
    total = 0.0
    for (head, _), lg in zip(spec.heads.items(), head_logits(spec, logits, labels)):
        lp = torch.log_softmax(lg, -1).gather(-1, labels[head].long().unsqueeze(-1)).squeeze(-1)
        total = total + masks[head] * lp
    return total


def culprit_heads(spec: PolicySpec, current: dict[str, int], rejected: dict[str, int]) -> dict[str, float]:
    """Which heads a negative example blames: those where the rejected choice differs from the action being
    followed, among the heads both actions use (the action head always counts); the same choice again (a
    redundant action) blames the action head. Blaming the whole choice let the loss lower it through a head
    nothing else anchors: before a grasp finishes, D_task's rows mask the target head, and rejected early
    transfers could teach it wrong targets (1-object pick2d: 5 of 7 failures drove to a stray target, nothing
    held). Online it did not help (1 object 96.5 % against 97.0 %, 2 objects 11.5 % against 20.0 %, one run each),
    so :class:`~tamp_ocp.workers.PolicyTrainer` uses it only with ``negative_blame='culprit'``."""
    used = lambda a: {"action", *spec.uses[spec.actions[int(a)]]}  # noqa: E731
    both = used(current["action"]) & used(rejected["action"])
    blamed = {h for h in spec.heads if h in both and int(current[h]) != int(rejected[h])} or {"action"}
    return {h: float(h in blamed) for h in spec.heads}


def negative_loss(spec: PolicySpec, logits: tuple[torch.Tensor, ...], rejected: dict[str, torch.Tensor],
                  culprit: dict[str, torch.Tensor] | None = None, eps: float = 1e-6) -> torch.Tensor:
    """Mean of −log(1 − p): p the probability of the rejected choice over the heads it uses, or with ``culprit``
    ({head: (B,) 0/1}, :func:`culprit_heads`) over the blamed heads only. Zero when p is already zero."""
    p = torch.exp(log_likelihood(spec, logits, rejected, culprit))
    return -torch.log(torch.clamp(1.0 - p, min=eps)).mean()


def motion_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(predicted, target)

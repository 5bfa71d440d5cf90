"""Losses of the report (Appendix A): task heads — cross-entropy summed over the heads an action uses; negative
examples (D_neg) — lower the likelihood of the rejected choice; motion — L2."""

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


def log_likelihood(spec: PolicySpec, logits: tuple[torch.Tensor, ...], labels: dict[str, torch.Tensor]) -> torch.Tensor:
    """(B,) log-probability of the whole choice (product over the heads the action uses), from raw logits."""
    masks = head_mask(spec, labels["action"])
    total = 0.0
    for (head, _), lg in zip(spec.heads.items(), head_logits(spec, logits, labels)):
        lp = torch.log_softmax(lg, -1).gather(-1, labels[head].long().unsqueeze(-1)).squeeze(-1)
        total = total + masks[head] * lp
    return total


def negative_loss(spec: PolicySpec, logits: tuple[torch.Tensor, ...], rejected: dict[str, torch.Tensor], eps: float = 1e-6) -> torch.Tensor:
    """Mean of −log(1 − p(rejected choice)): zero when the policy already gives it no probability."""
    p = torch.exp(log_likelihood(spec, logits, rejected))
    return -torch.log(torch.clamp(1.0 - p, min=eps)).mean()


def motion_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(predicted, target)

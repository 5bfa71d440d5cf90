"""The mistake classifier of the report's Part 2 (§2.4, Algorithm 5, Appendix): C_θ(x) ∈ [0, 1], the probability that
the policy makes a mistake within the next few steps from state x, a 2 × 64 ReLU MLP on the observation.

Targets come from a person's marks (:mod:`tamp_ocp.workers.labels`): a mark at step T gives 1 at T, e^{t − T} before it and
0 after. t and T are counted in labelling shifts of ``SHIFT`` = 6 policy steps: the report's states are 6 steps
apart, and e^{−6} per state would make every earlier row a negative."""

from __future__ import annotations

import torch
from torch import nn

from tamp_ocp.policy.networks import mlp

SHIFT = 6  # policy steps per unit of t in the targets: the labelling interface's shift


def mistake_targets(t: torch.Tensor, marked_t: torch.Tensor, shift: int = SHIFT) -> torch.Tensor:
    """(B,) targets of rows at steps ``t`` (B,) whose mark was at ``marked_t`` (B,): 1 at the mark, e^{(t − T)/shift}
    before it, 0 after it."""
    d = (t.double() - marked_t.double()) / shift
    return torch.where(d <= 0, torch.exp(d), torch.zeros_like(d)).float()


class MistakeClassifier(nn.Module):
    """``obs`` (B, d), in domain units, divided by ``obs_scale`` (d,) → logits (B,) of a mistake coming."""

    def __init__(self, obs_dim: int, obs_scale: torch.Tensor | None = None, hidden: tuple[int, ...] = (64, 64)):
        super().__init__()
        self.net = mlp(obs_dim, 1, hidden)
        self.register_buffer("obs_scale", torch.ones(obs_dim) if obs_scale is None else torch.as_tensor(obs_scale, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs / self.obs_scale).squeeze(-1)

    def probability(self, obs: torch.Tensor) -> torch.Tensor:
        """(B,) C_θ(x) ∈ [0, 1]."""
        return torch.sigmoid(self(obs))


def classifier_loss(model: MistakeClassifier, obs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy against the soft targets of :func:`mistake_targets` (mean over the batch)."""
    return nn.functional.binary_cross_entropy_with_logits(model(obs), targets)

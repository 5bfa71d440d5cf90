"""Task, motion and flat policies as torch modules, with the sizes of the report's Appendix A as defaults
(2 hidden layers, ReLU; task heads are logits of softmax heads). Every network divides its inputs by the spec's
scales (observation / obs_scale, parameters / param_scale); ``forward`` takes domain units. Controls come out in
the domain's units and axes: planar velocities predicted in the robot frame are rotated into the world when the
spec names the heading (``PolicySpec.heading_index``)."""

from __future__ import annotations

import math

import torch
from torch import nn

from tamp_ocp.policy.spec import PolicySpec


def mlp(inp: int, out: int, hidden: tuple[int, ...] = (96, 96)) -> nn.Sequential:
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


class EnsembleLinear(nn.Module):
    """``members`` independent affine maps applied at once: (K, B, inp) → (K, B, out), one batched matmul
    (``torch.baddbmm``) instead of K layers. Each member starts as :class:`torch.nn.Linear` does, weights and bias
    uniform in ±1/√inp, drawn apart."""

    def __init__(self, members: int, inp: int, out: int):
        super().__init__()
        bound = 1.0 / math.sqrt(inp)
        self.weight = nn.Parameter(torch.empty(members, inp, out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


def ensemble_mlp(members: int, inp: int, out: int, hidden: tuple[int, ...] = (96, 96)) -> nn.Sequential:
    """:func:`mlp` for ``members`` networks at once, of :class:`EnsembleLinear` layers: (K, B, inp) → (K, B, out)."""
    layers, d = [], inp
    for h in hidden:
        layers += [EnsembleLinear(members, d, h), nn.ReLU()]
        d = h
    layers.append(EnsembleLinear(members, d, out))
    return nn.Sequential(*layers)


class _Scaled(nn.Module):
    """The spec's observation scale as a buffer (not in the state dict: the spec a checkpoint stores carries it),
    and the robot → world rotation of predicted controls."""

    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec = spec
        scale = torch.ones(spec.obs_dim) if spec.obs_scale is None else torch.as_tensor(spec.obs_scale, dtype=torch.float32)
        self.register_buffer("obs_scale", scale, persistent=False)

    def to_world(self, observation: torch.Tensor, controls: torch.Tensor) -> torch.Tensor:
        """Controls (B, control_dim) with entries 0, 1 a velocity in the robot frame → the same in world axes,
        by the heading in the observation (normalised, so that any input gives a rotation)."""
        k = self.spec.heading_index
        if k is None:
            return controls
        heading = observation[..., k:k + 2]
        heading = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        c, s = heading[..., :1], heading[..., 1:]
        vx, vy = controls[..., :1], controls[..., 1:2]
        return torch.cat([c * vx - s * vy, s * vx + c * vy, controls[..., 2:]], dim=-1)


class TaskPolicyNet(_Scaled):
    """observation (B, obs_dim) → one raw logits tensor per head (B, spec.logit_sizes()[h]): n_choices, or one row
    per choice of the conditioning head (:func:`tamp_ocp.policy.heads.head_logits` picks the row). The body sees
    observation / obs_scale, then tanh(entry / fine scale) of the spec's fine entries.

    ``members`` = K > 1 makes it an ensemble (not in the report): K bodies of the same widths, initialised apart, on
    the same inputs (:func:`ensemble_mlp`). ``forward`` gives the mean of their logits, which is the mean of their
    log-probabilities up to a constant per softmax (a normalised geometric mean of the members' distributions);
    :meth:`member_logits` gives each member's, so that a loss trains every member on its own likelihood."""

    def __init__(self, spec: PolicySpec, hidden: tuple[int, ...] = (96, 96), members: int = 1):
        super().__init__(spec)
        if int(members) < 1:
            raise ValueError(f"members={members}: an ensemble of at least 1 body (1: the report's single network)")
        self.members = int(members)
        fine = spec.fine_indices()
        self.register_buffer("fine_index", torch.as_tensor(fine, dtype=torch.long), persistent=False)
        self.register_buffer("fine_scale", torch.as_tensor([spec.obs_fine_scale[i] for i in fine], dtype=torch.float32), persistent=False)
        # one member keeps the single network's layers and names (``body.*``), so its checkpoints load as before
        if self.members == 1:
            self.body = mlp(spec.task_input_dim(), sum(spec.logit_sizes()), hidden)
        else:
            self.bodies = ensemble_mlp(self.members, spec.task_input_dim(), sum(spec.logit_sizes()), hidden)

    def inputs(self, observation: torch.Tensor) -> torch.Tensor:
        """observation (B, obs_dim) → (B, spec.task_input_dim())."""
        parts = [observation / self.obs_scale]
        if len(self.fine_index):
            parts.append(torch.tanh(observation[..., self.fine_index] / self.fine_scale))
        return torch.cat(parts, dim=-1) if len(parts) > 1 else parts[0]

    def member_logits(self, observation: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """observation (B, obs_dim) → one raw logits tensor per head, (K, B, spec.logit_sizes()[h]): each member's."""
        x = self.inputs(observation)
        if self.members == 1:
            out = self.body(x).unsqueeze(0)
        else:
            out = self.bodies(x.reshape(1, -1, x.shape[-1]).expand(self.members, -1, -1))
        return tuple(torch.split(out.reshape(self.members, *x.shape[:-1], out.shape[-1]), self.spec.logit_sizes(), dim=-1))

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, ...]:
        if self.members == 1:
            return tuple(torch.split(self.body(self.inputs(observation)), self.spec.logit_sizes(), dim=-1))
        return tuple(head.mean(0) for head in self.member_logits(observation))


class AffineSelection(nn.Module):
    """Stage 1 for state observations: the continuous parameters of the chosen action, an exact affine
    selection of the observation (B, param_dim). No weights.

    The terms of all actions sit in (n_actions, max_terms) tables, padded with zero coefficients that read the
    observation's first entries, so one forward is a fixed handful of gathers whatever the batch (it runs at
    every step of a policy rollout, at batch 1)."""

    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec = spec
        self.width = spec.param_dim
        terms = [spec.selection.get(name, ()) for name in spec.actions]
        self.index_heads = sorted({t.index_head for ts in terms for t in ts}, key=list(spec.heads).index)
        padding = len(self.index_heads)  # a column of zeros: padded terms start at offset 0
        n_terms = max((len(ts) for ts in terms), default=0) or 1
        coef, offset, head = torch.zeros(len(terms), n_terms), torch.zeros(len(terms), n_terms, dtype=torch.long), torch.full((len(terms), n_terms), padding)
        for a, ts in enumerate(terms):
            for j, t in enumerate(ts):
                if t.width != self.width:
                    raise ValueError(f"selection term {t} of {spec.actions[a]!r}: width {t.width}, expected param_dim = {self.width}")
                coef[a, j], offset[a, j], head[a, j] = t.coef, t.offset, self.index_heads.index(t.index_head)
        self.register_buffer("coef", coef, persistent=False)
        self.register_buffer("offset", offset, persistent=False)
        self.register_buffer("head", head, persistent=False)
        self.register_buffer("lane", torch.arange(self.width), persistent=False)

    def forward(self, observation: torch.Tensor, choices: dict[str, torch.Tensor]) -> torch.Tensor:
        action = choices["action"].long()
        chosen = torch.stack([choices[h].long() for h in self.index_heads] + [torch.zeros_like(action)], dim=-1)  # (B, n_index_heads + 1)
        start = self.offset[action] + self.width * torch.gather(chosen, -1, self.head[action])  # (B, max_terms)
        idx = (start.unsqueeze(-1) + self.lane).flatten(-2)  # (B, max_terms · param_dim)
        values = torch.gather(observation, -1, idx).unflatten(-1, (-1, self.width))
        return (self.coef[action].to(observation.dtype).unsqueeze(-1) * values).sum(-2)


class MotionPolicyNet(_Scaled):
    """Stage 2: (observation, one-hot action, stage-1 parameters) → controls (B, control_dim), either one network
    conditioned on the action or one network per action (``separate=True``). It sees observation / obs_scale (0 at
    the spec's ``motion_masked_obs``), the action, params / param_scale, then tanh(params / param_fine_scale) where
    the spec sets it.

    ``members`` = K > 1 makes each network an ensemble of K (not in the report; :func:`ensemble_mlp`): ``forward``
    gives the mean of the members' controls, :meth:`member_controls` each member's."""

    def __init__(self, spec: PolicySpec, hidden: tuple[int, ...] = (64, 64), separate: bool = False, members: int = 1):
        super().__init__(spec)
        if int(members) < 1:
            raise ValueError(f"members={members}: an ensemble of at least 1 network (1: the report's single network)")
        self.separate, self.members = separate, int(members)
        n_act = spec.heads["action"]
        inp = spec.obs_dim + n_act + spec.param_dim * (2 if spec.param_fine_scale else 1)
        make = (lambda: mlp(inp, spec.control_dim, hidden)) if self.members == 1 else (lambda: ensemble_mlp(self.members, inp, spec.control_dim, hidden))
        self.nets = nn.ModuleList([make() for _ in range(n_act if separate else 1)])
        keep = torch.ones(spec.obs_dim)
        keep[list(spec.motion_masked_obs)] = 0.0
        self.register_buffer("obs_keep", keep / self.obs_scale, persistent=False)  # 1 / scale, 0 where masked

    def _inputs(self, observation: torch.Tensor, action: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        onehot = nn.functional.one_hot(action.long(), self.spec.heads["action"]).to(observation.dtype)
        parts = [observation * self.obs_keep, onehot, params / self.spec.param_scale]
        if self.spec.param_fine_scale:
            parts.append(torch.tanh(params / self.spec.param_fine_scale))
        return torch.cat(parts, dim=-1)

    def forward(self, observation: torch.Tensor, action: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        if self.members > 1:
            return self.member_controls(observation, action, params).mean(0)
        return self.to_world(observation, self._action_nets(self._inputs(observation, action, params), action))

    def _action_nets(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Inputs (…, inp) → robot-frame controls (…, control_dim): the one network, or each row's action's own;
        ``action`` has x's trailing batch dims (an ensemble's member dim in front broadcasts)."""
        if not self.separate:
            return self.nets[0](x)
        outs = torch.stack([net(x) for net in self.nets], dim=-2)  # (…, n_act, control_dim)
        index = action.long().view(*action.shape, 1, 1).expand(*outs.shape[:-2], 1, outs.shape[-1])
        return torch.gather(outs, -2, index).squeeze(-2)

    def member_controls(self, observation: torch.Tensor, action: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """(observation, action, params) with batch shape S → each member's controls (K, *S, control_dim)."""
        if self.members == 1:
            return self.forward(observation, action, params).unsqueeze(0)
        x = self._inputs(observation, action, params)
        lead, k = x.shape[:-1], self.members
        xs = x.reshape(1, -1, x.shape[-1]).expand(k, -1, -1)  # (K, N, inp): every member on the same rows
        out = self.to_world(observation.reshape(-1, observation.shape[-1]), self._action_nets(xs, action.reshape(-1)))
        return out.reshape(k, *lead, out.shape[-1])


class FlatPolicyNet(_Scaled):
    """The flat baseline: observation (goal included) → controls."""

    def __init__(self, spec: PolicySpec, hidden: tuple[int, ...] = (96, 96)):
        super().__init__(spec)
        self.net = mlp(spec.obs_dim, spec.control_dim, hidden)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.to_world(observation, self.net(observation / self.obs_scale))

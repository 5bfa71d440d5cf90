"""Key-addressed policies (TensorDictModule) and the hierarchy as one TensorDictSequential a TorchRL collector
can run.

Keys: the task policy reads ``"observation"`` and writes ``("plan", "<head>_logits")`` (raw: a conditioned head
has a row per choice of its conditioning head, :mod:`tamp_ocp.policy.heads`); the choice module writes
``("plan", "<head>")`` (argmax, or a sample at temperature λ), head by head; stage 1 writes ``("plan", "params")``;
stage 2 writes ``"action"`` (the controls, TorchRL's key), with the spec's binary controls snapped to ±1
(:func:`executed_controls`; the losses train the networks' raw outputs).

With a switch margin (``eval.switch_margin``, nats; not in the report) the choice module also reads the choice it
made at the step before, ``("plan", "committed")`` (n_heads,) int64 (−1 after a reset), and writes the new one to
``("next", "plan", "committed")``, as TorchRL's recurrent modules carry their state: the environment needs the
module's :meth:`~CommittedChoiceModule.make_tensordict_primer` (``torchrl.modules.utils.get_primers_from_module``).
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from tamp_ocp.policy.heads import choose
from tamp_ocp.policy.losses import log_likelihood
from tamp_ocp.policy.networks import AffineSelection, FlatPolicyNet, MotionPolicyNet, TaskPolicyNet
from tamp_ocp.policy.spec import PolicySpec


class Choose(nn.Module):
    """Raw logits → indices, heads in order: argmax when ``temperature`` is 0, else a sample from
    softmax(logits / temperature) (:func:`tamp_ocp.policy.heads.choose`)."""

    def __init__(self, spec: PolicySpec, temperature: float = 0.0):
        super().__init__()
        self.spec, self.temperature = spec, temperature

    def forward(self, *logits: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(choose(self.spec, logits, self.temperature).values())


class CommittedChoose(Choose):
    """:class:`Choose` with hysteresis: the choice of the step before stays unless the new one is more likely by at
    least ``switch_margin`` nats (log-probabilities over the heads each action uses, :func:`log_likelihood`).

    The report's task policy is queried at every step with no memory; at a near tie between two objects its argmax
    can switch back and forth as the robot moves, and the robot never reaches either (the structured rollouts never
    show this: Alg. 4 keeps an unfinished action). A finished action's successor is normally much likelier than the
    finished action, so a margin of about a nat does not hold it back (a margin of 4 nats did: docs/notes/learning_pick2d.md).

    forward(*raw_logits, committed (…, n_heads) int64, −1 for none) → (*choices (…,), committed (…, n_heads))."""

    def __init__(self, spec: PolicySpec, temperature: float = 0.0, switch_margin: float = 1.0):
        super().__init__(spec, temperature)
        self.switch_margin = switch_margin

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        *logits, committed = inputs
        new = choose(self.spec, tuple(logits), self.temperature)
        previous = {h: committed[..., i].clamp(min=0) for i, h in enumerate(self.spec.heads)}
        gain = log_likelihood(self.spec, tuple(logits), new) - log_likelihood(self.spec, tuple(logits), previous)
        keep = (committed[..., 0] >= 0) & (gain < self.switch_margin)
        out = tuple(torch.where(keep, previous[h], new[h]) for h in self.spec.heads)
        return (*out, torch.stack(out, -1))


class CommittedChoiceModule(TensorDictModule):
    """The choice module of a policy with a switch margin: also reads ``("plan", "committed")`` and writes
    ``("next", "plan", "committed")``; :meth:`make_tensordict_primer` gives the environment that entry (−1 after a
    reset)."""

    def __init__(self, spec: PolicySpec, temperature: float, switch_margin: float):
        super().__init__(CommittedChoose(spec, temperature, switch_margin),
                         in_keys=[("plan", f"{h}_logits") for h in spec.heads] + [("plan", "committed")],
                         out_keys=[("plan", h) for h in spec.heads] + [("next", "plan", "committed")])

    def make_tensordict_primer(self):
        """TorchRL's primer hook (``get_primers_from_module``); torchrl is imported here so that the policies need
        torch and tensordict only."""
        from torchrl.data import Composite, Unbounded
        from torchrl.envs import TensorDictPrimer

        return TensorDictPrimer(Composite({("plan", "committed"): Unbounded(shape=(len(self.module.spec.heads),), dtype=torch.int64)}), default_value=-1)


def executed_controls(spec: PolicySpec, controls: torch.Tensor) -> torch.Tensor:
    """Controls (…, control_dim) as a policy executes them: the spec's ``binary_controls`` snapped to their sign
    (≥ 0 → 1), the rest as predicted."""
    if not spec.binary_controls:
        return controls
    idx = list(spec.binary_controls)
    out = controls.clone()
    out[..., idx] = torch.where(controls[..., idx] >= 0, 1.0, -1.0).to(controls.dtype)
    return out


class _Executed(nn.Module):
    """A controls network (stage 2 or flat) followed by :func:`executed_controls`."""

    def __init__(self, spec: PolicySpec, net: nn.Module):
        super().__init__()
        self.spec, self.net = spec, net

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return executed_controls(self.spec, self.net(*inputs))


class _Stage1(nn.Module):
    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec, self.select = spec, AffineSelection(spec)

    def forward(self, observation, *choices):
        return self.select(observation, dict(zip(self.spec.heads, choices)))


def task_policy(spec: PolicySpec, net: TaskPolicyNet) -> TensorDictModule:
    return TensorDictModule(net, in_keys=["observation"], out_keys=[("plan", f"{h}_logits") for h in spec.heads])


def choice_module(spec: PolicySpec, temperature: float = 0.0, switch_margin: float = 0.0) -> TensorDictModule:
    """Argmax (or sample) at every step; with ``switch_margin`` > 0, a :class:`CommittedChoiceModule`."""
    if switch_margin > 0:
        return CommittedChoiceModule(spec, temperature, switch_margin)
    return TensorDictModule(Choose(spec, temperature), in_keys=[("plan", f"{h}_logits") for h in spec.heads],
                            out_keys=[("plan", h) for h in spec.heads])


def motion_policy(spec: PolicySpec, net: MotionPolicyNet) -> TensorDictSequential:
    """Stage 1 + stage 2, reading the chosen ``("plan", head)`` indices."""
    stage1 = TensorDictModule(_Stage1(spec), in_keys=["observation"] + [("plan", h) for h in spec.heads], out_keys=[("plan", "params")])
    stage2 = TensorDictModule(_Executed(spec, net), in_keys=["observation", ("plan", "action"), ("plan", "params")], out_keys=["action"])
    return TensorDictSequential(stage1, stage2)


def motion_controls(spec: PolicySpec, net: MotionPolicyNet):
    """Callable (obs (B, d), labels {head: (B,)}) → controls (B, control_dim): stage 1 then stage 2, for
    the motion planner's policy rollouts and the structured rollouts."""
    stage1, stage2 = AffineSelection(spec), _Executed(spec, net)
    return lambda obs, labels: stage2(obs, labels["action"], stage1(obs, labels))


def _widths_of(weights: dict, prefix: str) -> tuple[tuple[int, ...], int]:
    """Hidden widths (outputs of all but the last layer) and members of the MLP at ``prefix.<i>.weight``:
    :class:`torch.nn.Linear` weights are (out, in), one member; :class:`EnsembleLinear` weights (members, in, out)."""
    layers = [v for _, v in sorted((int(k[len(prefix) + 1:].split(".")[0]), v) for k, v in weights.items()
                                   if k.startswith(prefix + ".") and k.endswith(".weight"))]
    if layers[0].dim() == 2:
        return tuple(int(v.shape[0]) for v in layers[:-1]), 1
    return tuple(int(v.shape[-1]) for v in layers[:-1]), int(layers[0].shape[0])


def net_from_weights(spec: PolicySpec, kind: str, weights: dict):
    """The network of ``kind`` ('task', 'motion' or 'flat') loaded with ``weights``; its hidden widths, its ensemble's
    members and, for motion, one network per action or one in all are read off the weights, so any training config
    loads."""
    if kind == "task":
        hidden, members = _widths_of(weights, "body" if "body.0.weight" in weights else "bodies")
        net = TaskPolicyNet(spec, hidden, members=members)
    elif kind == "motion":
        hidden, members = _widths_of(weights, "nets.0")
        net = MotionPolicyNet(spec, hidden, separate=any(k.startswith("nets.1") for k in weights), members=members)
    elif kind == "flat":
        net = FlatPolicyNet(spec, _widths_of(weights, "net")[0])
    else:
        raise ValueError(f"kind={kind!r}: one of 'task', 'motion', 'flat'")
    net.load_state_dict(weights)
    return net


def hierarchical_policy(spec: PolicySpec, task_net: TaskPolicyNet, motion_net: MotionPolicyNet, temperature: float = 0.0,
                        switch_margin: float = 0.0) -> TensorDictSequential:
    return TensorDictSequential(task_policy(spec, task_net), choice_module(spec, temperature, switch_margin), motion_policy(spec, motion_net))


def flat_policy(net: FlatPolicyNet) -> TensorDictModule:
    return TensorDictModule(_Executed(net.spec, net), in_keys=["observation"], out_keys=["action"])

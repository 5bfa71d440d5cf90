"""The PPO baseline's networks (report §1.4.3: Stable Baselines' PPO with its default settings), as TorchRL modules.

As Stable Baselines' ``MlpPolicy``: separate actor and critic MLPs of two 64-unit tanh layers on the observation
(divided by the spec's ``obs_scale``); the actor gives the mean of a diagonal Gaussian over the controls, whose
log-standard deviation is a state-independent parameter starting at 0; the environment clips the sampled controls
to their limits (:class:`~tamp_ocp.envs.DomainEnv`). Keys: ``observation`` (d,) → ``loc``, ``scale`` (c,),
``action`` (c,), ``action_log_prob``; the critic ``observation`` → ``state_value`` (1,). Evaluation takes the mean
(TorchRL's deterministic interaction type)."""

from __future__ import annotations

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator

from tamp_ocp.policy.spec import PolicySpec

PPO_HIDDEN = (64, 64)  # Stable Baselines' MlpPolicy


def _tanh_mlp(d_in: int, d_out: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers, d = [], d_in
    for h in hidden:
        layers += [nn.Linear(d, h), nn.Tanh()]
        d = h
    return nn.Sequential(*layers, nn.Linear(d, d_out))


class _Scaled(nn.Module):
    """``net(obs / obs_scale)``."""

    def __init__(self, net: nn.Module, obs_scale):
        super().__init__()
        self.net = net
        self.register_buffer("obs_scale", torch.as_tensor(obs_scale, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs / self.obs_scale)


def ppo_actor(spec: PolicySpec, hidden: tuple[int, ...] = PPO_HIDDEN) -> ProbabilisticActor:
    """The Gaussian policy: ``observation`` → ``action`` (sampled while collecting, the mean when evaluating)."""
    scale = spec.obs_scale or (1.0,) * spec.obs_dim
    body = nn.Sequential(_Scaled(_tanh_mlp(spec.obs_dim, spec.control_dim, hidden), scale),
                         AddStateIndependentNormalScale(spec.control_dim, scale_mapping="exp", init_value=0.0))
    module = TensorDictModule(body, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(module, in_keys=["loc", "scale"], out_keys=["action"], distribution_class=IndependentNormal,
                              return_log_prob=True)


def ppo_critic(spec: PolicySpec, hidden: tuple[int, ...] = PPO_HIDDEN) -> ValueOperator:
    """V(observation) → ``state_value``."""
    scale = spec.obs_scale or (1.0,) * spec.obs_dim
    return ValueOperator(_Scaled(_tanh_mlp(spec.obs_dim, 1, hidden), scale), in_keys=["observation"])


def ppo_actor_from_weights(spec: PolicySpec, weights: dict) -> ProbabilisticActor:
    """The actor of a checkpoint (its hidden widths read off the weights)."""
    layers = sorted((int(k.split(".net.")[1].split(".")[0]), v) for k, v in weights.items() if ".net." in k and k.endswith(".weight"))
    widths = [int(v.shape[0]) for _, v in layers]
    actor = ppo_actor(spec, tuple(widths[:-1]))
    actor.load_state_dict(weights)
    return actor

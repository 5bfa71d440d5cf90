"""The TorchRL env: specs, and the symbolic state in the tensordict matches the domain's predicates."""

import torch
from torchrl.envs.utils import check_env_specs

from tamp_ocp.domains import make_domain
from tamp_ocp.envs import DomainEnv
from tamp_ocp.task import Atom


def test_pick2d_env_specs_and_rollout():
    env = DomainEnv(make_domain("pick2d", n_objects=1), max_steps=5, seed=0)
    check_env_specs(env)
    td = env.rollout(7)
    assert td.shape[0] == 5 and td[-1]["next", "truncated"].item()  # truncated at max_steps
    assert td["observation"].shape == (5, env.domain.observation_size)
    first = env.reset()
    sym = dict(zip(env.atoms, first["symbolic"].tolist()))
    assert sym[Atom("handempty", ())] and not sym[Atom("holding", ("obj0",))]
    assert first["goal"].item() == env.state.goal[0]
    assert torch.equal(first["observation"], torch.as_tensor(env.domain.observe_state(env.state)))

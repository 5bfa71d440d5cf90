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


def test_a_non_finite_action_is_refused_counted_and_ends_the_episode():
    """A NaN from a policy never reaches the simulator: the state stays, the episode ends truncated, the env and
    the evaluation count it; the OCP's policy start falls back to the cold guess, with no reference to follow."""
    import numpy as np

    from tamp_ocp.runtime import evaluate
    from tamp_ocp.workers import initialize_from_policy

    domain = make_domain("pick2d", n_objects=1)
    env = DomainEnv(domain, max_steps=5, seed=0)
    td = env.reset()
    before = env.sim.state()
    td["action"] = torch.tensor([float("nan"), 0.0, 0.0, 0.0])
    out = env.step(td)["next"]
    after = env.sim.state()
    assert np.array_equal(after.robot, before.robot) and np.array_equal(after.objects, before.objects)
    assert out["truncated"].item() and out["done"].item() and not out["terminated"].item() and env.refused_steps == 1
    env.reset()
    td = env.rand_step(env.reset())  # a finite action steps as before
    assert not td["next", "done"].item() and env.refused_steps == 1

    class NanPolicy(torch.nn.Module):
        def forward(self, td):
            return td.set("action", torch.full((4,), float("nan")))

    result = evaluate(domain, NanPolicy(), [domain.sample_problem(s) for s in range(3)], max_steps=5, progress=False)
    assert result["refused_steps"] == 3 and result["success_rate"] == 0.0 and result["mean_steps"] == 1

    state = domain.reset(env.sim, domain.sample_problem(0))
    action = domain.ground_action(domain.action_labels("moveto_and_grasp(obj0)"))
    prob, cold = domain.build_ocp(action, state)
    guess = initialize_from_policy(domain, env.sim, lambda obs, labels: torch.full((1, 4), float("nan")), action, prob, cold, 0.1)
    assert np.array_equal(guess, cold) and "follow_policy" not in prob.costs

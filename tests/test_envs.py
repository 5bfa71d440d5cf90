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


def test_a_simulator_that_diverges_ends_the_episode_on_its_last_good_observation_and_is_counted():
    """MuJoCo really diverges (a velocity beyond its 1e10 limit): dm_control raises PhysicsError, which the pick2d
    sim names SimulationUnstable; the env ends the episode truncated on the observation before the step, counts it,
    and the next episode runs from a clean reset."""
    import numpy as np

    domain = make_domain("pick2d", n_objects=1)
    env = DomainEnv(domain, max_steps=5, seed=0)
    td = env.reset()
    env.sim.physics.data.qvel[:] = 1e12
    td["action"] = torch.zeros(4)
    out = env.step(td)["next"]
    assert env.unstable_steps == 1 and out["truncated"].item() and out["done"].item() and not out["terminated"].item()
    assert torch.equal(out["observation"], td["observation"]) and out["step"].item() == 1
    td = env.rand_step(env.reset())
    assert not td["next", "done"].item() and np.all(np.isfinite(env.sim.physics.data.qpos)) and env.unstable_steps == 1


def test_robosuite_names_mujocos_silent_reset_after_a_divergence():
    """robosuite steps on after MuJoCo resets a diverged state to the home pose; the sim reads MuJoCo's warning
    counters and raises SimulationUnstable naming the warning."""
    import mujoco
    import numpy as np
    import pytest

    from tamp_ocp.domains.robosuite.sim import UNSTABLE_WARNINGS
    from tamp_ocp.errors import SimulationUnstable

    assert UNSTABLE_WARNINGS == {int(getattr(mujoco.mjtWarning, n)): n for n in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")}
    domain = make_domain("robosuite", n_objects=1)
    sim = domain.make_sim()
    domain.reset(sim, domain.sample_problem(0))
    sim.step(np.zeros(8))  # a normal step raises nothing
    sim.env.sim.data.qvel[:] = 1e12
    with pytest.raises(SimulationUnstable, match="mjWARN_BADQVEL"):
        sim.step(np.zeros(8))
    domain.reset(sim, domain.sample_problem(0))
    sim.step(np.zeros(8))  # the warning counters are cleared for the next step

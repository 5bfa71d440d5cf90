"""The shipped models (models/*.pt): each has its card, loads without running code (weights_only), reads the
observation this code builds for its domain, and drives the simulator."""

from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from tamp_ocp.config import build_domain, load_config
from tamp_ocp.envs import DomainEnv
from tamp_ocp.policy import spec_differences
from tamp_ocp.runtime import policy_from_checkpoint

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.pt"))


def test_models_are_shipped():
    assert {m.stem for m in MODELS} >= {"robosuite_1obj"}


@pytest.mark.parametrize("path", MODELS, ids=[m.stem for m in MODELS])
def test_a_shipped_model_loads_safely_and_drives_its_domain(path):
    card = path.with_suffix(".md").read_text()
    state = torch.load(path, weights_only=True)  # tensors and plain containers only
    assert state["commit"] in card and "success" in card and path.stat().st_size < 5e6
    assert "datasets" not in state and all(set(t) == {"net"} for t in state["trainers"].values())  # weights alone
    cfg = load_config(list(OmegaConf.create(state["overrides"])))
    domain = build_domain(cfg)
    assert not spec_differences(state["spec"], domain.policy_spec())
    policy = policy_from_checkpoint(state)
    env = DomainEnv(domain, max_steps=5, problems=[domain.sample_problem(1000000)])
    with torch.no_grad():
        td = env.rollout(5, policy)
    assert td.shape[0] == 5 and torch.isfinite(td["action"]).all()
    q = td["observation"][:, :7]  # the joints (the observation starts with them) move under the policy's commands
    assert (td["next", "observation"][-1, :7] - q[0]).abs().max() > 1e-3


def test_a_model_is_refused_by_a_domain_whose_inputs_it_was_not_trained_on():
    """The 1-object model on 2 objects: its networks would read other inputs, and loading it against that domain
    names the fields that differ instead of failing inside the first layer."""
    from tamp_ocp.errors import CheckpointMismatch

    state = torch.load(MODELS[0].parent / "robosuite_1obj.pt", weights_only=True)
    overrides = list(OmegaConf.create(state["overrides"]))
    assert policy_from_checkpoint(state, domain=build_domain(load_config(overrides))) is not None
    with pytest.raises(CheckpointMismatch, match="obs_dim.*differ.*another domain or object count"):
        policy_from_checkpoint(state, domain=build_domain(load_config([*overrides, "domain.n_objects=2"])))

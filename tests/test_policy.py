"""Policies: losses, stage-1 selection vs a hand computation, negatives lower the rejected choice, the hierarchy
as one TensorDictSequential."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from tamp_ocp.config import load_config
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import observation_slices
from tamp_ocp.policy import (
    AffineSelection,
    CommittedChoose,
    FlatPolicyNet,
    MotionPolicyNet,
    PolicySpec,
    TaskPolicyNet,
    choose,
    culprit_heads,
    flat_policy,
    head_logits,
    hierarchical_policy,
    log_likelihood,
    motion_loss,
    negative_loss,
    net_from_weights,
    task_loss,
)

DOMAIN = make_domain("pick2d", n_objects=2)
SPEC = PolicySpec(**DOMAIN.policy_spec())


def batch(n=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, SPEC.obs_dim, generator=g)


def test_stage1_is_the_exact_selection():
    obs = batch(3)
    sl = observation_slices(2)
    choices = {"action": torch.tensor([0, 1, 2]), "object": torch.tensor([1, 0, 1]), "target": torch.tensor([3, 5, 7])}
    out = AffineSelection(SPEC)(obs, choices)
    o = obs.numpy()
    grip_to_obj = o[:, sl["grip_to_obj"]].reshape(3, 2, 2)
    grip_to_targ = o[:, sl["grip_to_targ"]].reshape(3, 8, 2)
    expected = np.stack([grip_to_obj[0, 1], grip_to_targ[1, 5] - grip_to_obj[1, 0], grip_to_targ[2, 7] - grip_to_obj[2, 1]])
    assert np.allclose(out.numpy(), expected, atol=1e-6)


def test_task_loss_sums_cross_entropy_over_used_heads():
    net = TaskPolicyNet(SPEC)
    obs = batch(2)
    labels = {"action": torch.tensor([0, 1]), "object": torch.tensor([1, 0]), "target": torch.tensor([4, 2])}
    logits = net(obs)
    # the target head has a row of 8 logits per object: the labelled object's row is the target distribution
    rows = logits[2].reshape(2, 2, 8)[torch.arange(2), labels["object"]]
    per_head = (logits[0], logits[1], rows)
    ce = [torch.nn.functional.cross_entropy(lg, labels[h], reduction="none") for h, lg in zip(SPEC.heads, per_head)]
    # sample 0 is a grasp: its target head is masked out
    expected = ((ce[0][0] + ce[1][0]) + (ce[0][1] + ce[1][1] + ce[2][1])) / 2
    assert task_loss(SPEC, logits, labels).item() == pytest.approx(expected.item(), rel=1e-6)
    assert motion_loss(torch.ones(3, 4), torch.zeros(3, 4)).item() == pytest.approx(1.0)


def test_target_head_is_read_at_the_row_of_the_chosen_object():
    """Raw logits by hand: object 1 wins, its row prefers target 5, object 0's row target 2."""
    assert SPEC.logit_sizes() == [3, 2, 16]
    target_rows = torch.zeros(1, 2, 8)
    target_rows[0, 0, 2], target_rows[0, 1, 5] = 30.0, 30.0
    raw = (torch.tensor([[0.0, 3.0, 0.0]]), torch.tensor([[0.0, 3.0]]), target_rows.reshape(1, 16))
    assert {h: int(v) for h, v in choose(SPEC, raw).items()} == {"action": 1, "object": 1, "target": 5}
    picked = head_logits(SPEC, raw, {"action": torch.tensor([1]), "object": torch.tensor([0]), "target": torch.tensor([0])})
    assert torch.equal(picked[2], target_rows[:, 0])
    # sampled at temperature 1 from equal object logits: every target comes from its own object's row
    flat = (raw[0].expand(200, 3), torch.zeros(200, 2), raw[2].expand(200, 16))
    c = choose(SPEC, flat, temperature=1.0, generator=torch.Generator().manual_seed(0))
    assert 50 < int(c["object"].sum()) < 150 and torch.equal(c["target"], torch.where(c["object"] == 1, 5, 2))
    with pytest.raises(ValueError, match="conditioned"):
        PolicySpec(**{**DOMAIN.policy_spec(), "conditioned": {"object": "target"}})


def fitted_task_net(spec, obs, labels, steps=60):
    """A task net (seed 0) after ``steps`` Adam steps (lr 1e-2) on the task loss of ``obs`` / ``labels``."""
    torch.manual_seed(0)
    net = TaskPolicyNet(spec)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(steps):
        opt.zero_grad()
        task_loss(spec, net(obs), labels).backward()
        opt.step()
    return net


def test_conditioned_target_head_learns_a_goal_per_object():
    """One observation labelled (obj0, targ1) and (obj1, targ6): independent heads can only give each target 1/2;
    the conditioned head learns both (teacher forcing on the labelled object)."""
    obs = batch(1).expand(2, -1)
    labels = {"action": torch.tensor([1, 1]), "object": torch.tensor([0, 1]), "target": torch.tensor([1, 6])}
    net = fitted_task_net(SPEC, obs, labels)
    p_target = head_logits(SPEC, net(obs), labels)[2].softmax(-1)
    assert p_target[0, 1] > 0.9 and p_target[1, 6] > 0.9


def test_conditioned_object_head_learns_an_object_per_action():
    """``conditioned={"object": "action", ...}`` (not pick2d's default: one 60-min 2-object run with it reached 11.5 %,
    against 26.5 % without). One observation labelled place(obj0) and grasp(obj1), 9 to 1: the shared object head
    says object 0 for the grasp too; a head with a row per action picks object 1 once the grasp is chosen."""
    obs = batch(1).expand(10, -1)
    labels = {"action": torch.tensor([2] * 9 + [0]), "object": torch.tensor([0] * 9 + [1]), "target": torch.tensor([4] * 10)}

    def p_object(spec, actions):
        """Object probabilities (2,) for each action in ``actions``, from one fitted net."""
        raw = fitted_task_net(spec, obs, labels)(obs[:1])
        assert int(choose(spec, raw)["action"]) == 2  # the majority action
        return [head_logits(spec, raw, {"action": torch.tensor([a]), "object": torch.tensor([0]), "target": torch.tensor([0])})[1].softmax(-1)[0]
                for a in actions]

    per_action = PolicySpec(**{**DOMAIN.policy_spec(), "conditioned": {"object": "action", "target": "object"}})
    grasp, place = p_object(per_action, (0, 2))
    assert grasp[1] > 0.9 and place[0] > 0.9
    (shared_grasp,) = p_object(SPEC, (0,))
    assert shared_grasp[1] < 0.5


def test_negatives_blame_the_heads_that_differ_from_the_action_followed():
    def lab(a, o, t=0):
        return {"action": a, "object": o, "target": t}
    grasp0, transfer0_5 = lab(0, 0), lab(1, 0, 5)
    assert culprit_heads(SPEC, grasp0, transfer0_5) == {"action": 1.0, "object": 0.0, "target": 0.0}  # switched too early
    assert culprit_heads(SPEC, transfer0_5, lab(1, 0, 3)) == {"action": 0.0, "object": 0.0, "target": 1.0}  # changed target
    assert culprit_heads(SPEC, grasp0, lab(0, 1)) == {"action": 0.0, "object": 1.0, "target": 0.0}
    assert culprit_heads(SPEC, transfer0_5, transfer0_5) == {"action": 1.0, "object": 0.0, "target": 0.0}  # redundant


def test_blamed_negatives_leave_the_unanchored_target_head_alone():
    """Before a grasp finishes, D_task labels the grasp (target head masked) and D_neg rejects an early
    transfer(obj0, targ5). Blamed on the action, the negative's gradient lowers the transfer logit and does not
    reach the target logits at all; blamed on the whole choice it also lowers targ5 (what taught 1-object
    policies to drive to stray targets)."""
    raw = [torch.zeros(4, n, requires_grad=True) for n in SPEC.logit_sizes()]
    rejected = {"action": torch.ones(4, dtype=torch.long), "object": torch.zeros(4, dtype=torch.long), "target": torch.full((4,), 5)}
    blame = {h: torch.full((4,), v) for h, v in culprit_heads(SPEC, {"action": 0, "object": 0, "target": 0}, {"action": 1, "object": 0, "target": 5}).items()}
    negative_loss(SPEC, tuple(raw), rejected, blame).backward()
    assert (raw[0].grad[:, 1] > 0).all() and raw[1].grad.abs().max() == 0 and raw[2].grad.abs().max() == 0
    for r in raw:
        r.grad = None
    negative_loss(SPEC, tuple(raw), rejected).backward()
    assert (raw[2].grad.reshape(4, 2, 8)[:, 0, 5] > 0).all()  # descent lowers targ5 in obj0's row


def test_negative_examples_lower_the_rejected_choice():
    torch.manual_seed(0)
    net = TaskPolicyNet(SPEC)
    obs = batch(8)
    rejected = {"action": torch.full((8,), 1), "object": torch.zeros(8, dtype=torch.long), "target": torch.full((8,), 3)}
    before = log_likelihood(SPEC, net(obs), rejected).exp().mean().item()
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(20):
        opt.zero_grad()
        negative_loss(SPEC, net(obs), rejected).backward()
        opt.step()
    after = log_likelihood(SPEC, net(obs), rejected).exp().mean().item()
    assert after < 0.5 * before


@pytest.mark.parametrize("separate", [False, True])
def test_hierarchy_runs_as_one_tensordict_sequential(separate):
    policy = hierarchical_policy(SPEC, TaskPolicyNet(SPEC), MotionPolicyNet(SPEC, separate=separate))
    td = policy(TensorDict({"observation": batch(4)}, batch_size=[4]))
    assert td["action"].shape == (4, 4) and td["plan", "params"].shape == (4, 2)
    assert td["plan", "object"].max() < 2 and td["plan", "target"].max() < 8
    assert flat_policy(FlatPolicyNet(SPEC))(TensorDict({"observation": batch(4)}, batch_size=[4]))["action"].shape == (4, 4)


def test_a_switch_margin_keeps_the_last_choice_until_a_new_one_is_likelier_by_it():
    """Hand logits, margin 1 nat. Rows: grasp with object 1 ahead of object 0 by 0.9 nats (kept: grasp obj 0), by 1.1
    (switched), by 0.9 with no last choice (argmax); a transfer followed by place, 5 nats likelier on the action head,
    the same object and target (switched). The new committed row is the choice itself."""
    action = torch.tensor([[5.0, 0, 0], [5.0, 0, 0], [5.0, 0, 0], [0, 0, 5.0]])
    objects = torch.tensor([[0, 0.9], [0, 1.1], [0, 0.9], [3.0, 0]])
    targets = torch.zeros(4, 16)
    targets[3, 4] = 6.0  # object 0's row: target 4, as held
    committed = torch.tensor([[0, 0, 7], [0, 0, 7], [-1, -1, -1], [1, 0, 4]])
    *chosen, new_committed = CommittedChoose(SPEC, switch_margin=1.0)(action, objects, targets, committed)
    # heads: action, object, target (an unused head rides along: row 0 keeps its last target 7)
    assert [c.tolist() for c in chosen] == [[0, 0, 0, 2], [0, 1, 1, 0], [7, 0, 0, 4]]
    assert torch.equal(new_committed, torch.stack(chosen, -1))


def test_committed_choices_ride_the_environment_between_steps():
    """The choice module's state goes through the env as TorchRL's recurrent state does: −1 after the reset, then
    each step's choice; an unbounded margin never leaves the first choice; margin 0 carries nothing."""
    from torchrl.envs import TransformedEnv
    from torchrl.envs.utils import check_env_specs
    from torchrl.modules.utils import get_primers_from_module

    from tamp_ocp.envs import DomainEnv
    from tamp_ocp.runtime import evaluate

    domain = make_domain("pick2d", n_objects=2)
    torch.manual_seed(0)
    task, motion = TaskPolicyNet(SPEC), MotionPolicyNet(SPEC)
    assert get_primers_from_module(hierarchical_policy(SPEC, task, motion), warn=False) is None
    for margin in (1.0, 1e9):
        policy = hierarchical_policy(SPEC, task, motion, switch_margin=margin)
        env = TransformedEnv(DomainEnv(domain, max_steps=8, seed=1), get_primers_from_module(policy))
        check_env_specs(env)
        with torch.no_grad():
            td = env.rollout(8, policy=policy)
        chosen = torch.stack([td["plan", h] for h in SPEC.heads], -1)
        assert torch.equal(td["plan", "committed"][0], torch.full((3,), -1))
        assert torch.equal(td["plan", "committed"][1:], chosen[:-1])
    assert (chosen == chosen[0]).all()  # 1e9 nats: the first choice for good
    assert evaluate(domain, policy, [domain.sample_problem(0)], max_steps=5)["mean_steps"] == 5


def test_policies_execute_the_gripper_as_its_sign_and_train_the_raw_output():
    """pick2d's gripper is a binary control: the hierarchy, the flat policy and the planners' motion callable
    give sign(raw) for it and the raw net output elsewhere; the motion loss still sees the raw value."""
    from tamp_ocp.policy import motion_controls

    assert SPEC.binary_controls == (3,) and PolicySpec(**make_domain("pick2d", n_objects=2, binary_gripper=False).policy_spec()).binary_controls == ()
    torch.manual_seed(0)
    task, motion, flat = TaskPolicyNet(SPEC), MotionPolicyNet(SPEC), FlatPolicyNet(SPEC)
    obs = batch(64)
    with torch.no_grad():  # centre the untrained gripper outputs on 0, so that both signs occur
        plan = hierarchical_policy(SPEC, task, motion)(TensorDict({"observation": obs}, batch_size=[64]))
        motion.nets[0][-1].bias[3] -= motion(obs, plan["plan", "action"], plan["plan", "params"])[:, 3].median()
        flat.net[-1].bias[3] -= flat(obs)[:, 3].median()
        td = hierarchical_policy(SPEC, task, motion)(TensorDict({"observation": obs}, batch_size=[64]))
        raw = motion(obs, td["plan", "action"], td["plan", "params"])
        labels = {h: td["plan", h] for h in SPEC.heads}
        flat_raw, flat_u = flat(obs), flat_policy(flat)(TensorDict({"observation": obs}, batch_size=[64]))["action"]
    for out in (raw, flat_raw):
        assert (out[:, 3] > 0).any() and (out[:, 3] < 0).any() and not torch.isin(out[:, 3], torch.tensor([-1.0, 1.0])).any()
    for executed, net_out in ((td["action"], raw), (motion_controls(SPEC, motion)(obs, labels), raw), (flat_u, flat_raw)):
        assert torch.equal(executed[:, 3], torch.where(net_out[:, 3] >= 0, 1.0, -1.0))
        assert torch.equal(executed[:, :3], net_out[:, :3])
    # the trainer fits the raw output: against the executed controls as targets its loss is the gripper's gap alone
    from tamp_ocp.workers import PolicyTrainer

    trainer = PolicyTrainer("motion", SPEC, None, cfg=load_config())
    trainer.net.load_state_dict(motion.state_dict())
    rows = TensorDict({"observation": obs, "control": td["action"], **labels}, batch_size=[64])
    gap = motion_loss(raw, td["action"]).item()
    assert gap > 0 and trainer.loss(rows).item() == pytest.approx(gap, rel=1e-5)
    with pytest.raises(ValueError, match="binary_controls"):
        PolicySpec(**{**DOMAIN.policy_spec(), "binary_controls": (4,)})


def test_action_labels_from_plan_text():
    assert DOMAIN.action_labels("transfer(obj1, targ4)") == {"action": 1, "object": 1, "target": 4}
    assert DOMAIN.action_labels("moveto_and_grasp(obj0)")["action"] == 0


def test_networks_see_the_observation_in_the_domain_scales():
    """The same weights see observation / obs_scale and params / param_scale (controls stay in domain units)."""
    fine = ("param_fine_scale", "obs_fine_scale")  # the fine scales have tests of their own
    raw = PolicySpec(**{k: v for k, v in DOMAIN.policy_spec().items() if k not in ("obs_scale", "param_scale") + fine})
    spec = PolicySpec(**{**DOMAIN.policy_spec(), **dict.fromkeys(fine)})
    obs_scale = torch.tensor(SPEC.obs_scale)
    sl = observation_slices(2)
    assert obs_scale[sl["goal"]].eq(1).all() and obs_scale[sl["grip_to_obj"]].eq(5).all() and obs_scale[sl["lidar"]].eq(5).all()
    assert SPEC.param_scale == 5.0
    obs = batch(3) * 4
    choices = {"action": torch.tensor([0, 1, 2]), "object": torch.tensor([1, 0, 1]), "target": torch.tensor([3, 5, 7])}
    params = AffineSelection(SPEC)(obs, choices)
    for separate in (False, True):
        scaled, plain = MotionPolicyNet(spec, separate=separate), MotionPolicyNet(raw, separate=separate)
        plain.load_state_dict(scaled.state_dict())
        expected = plain(obs / obs_scale, choices["action"], params / SPEC.param_scale)
        assert torch.allclose(scaled(obs, choices["action"], params), expected, atol=1e-6)
    task, task_plain = TaskPolicyNet(spec), TaskPolicyNet(raw)
    task_plain.load_state_dict(task.state_dict())
    assert all(torch.allclose(a, b) for a, b in zip(task(obs), task_plain(obs / obs_scale)))
    flat, flat_plain = FlatPolicyNet(spec), FlatPolicyNet(raw)
    flat_plain.load_state_dict(flat.state_dict())
    assert torch.allclose(flat(obs), flat_plain(obs / obs_scale), atol=1e-6)
    with pytest.raises(ValueError, match="obs_scale has 3 entries"):
        PolicySpec(**{**DOMAIN.policy_spec(), "obs_scale": [1.0, 1.0, 1.0]})


def test_planar_controls_are_predicted_in_the_robot_frame():
    """pick2d names the heading: the networks' x, y velocity is what the same weights predict without it (the
    robot frame), turned by the yaw into world axes; yaw rate and gripper pass unchanged."""
    assert SPEC.heading_index == observation_slices(2)["heading"].start
    robot_frame = PolicySpec(**{**DOMAIN.policy_spec(), "heading_index": None})
    obs = batch(3)
    yaw = np.array([0.3, -2.0, 3.0])
    obs[:, SPEC.heading_index] = torch.tensor(np.cos(yaw), dtype=torch.float32)
    obs[:, SPEC.heading_index + 1] = torch.tensor(np.sin(yaw), dtype=torch.float32)
    choices = {"action": torch.tensor([0, 1, 2]), "object": torch.tensor([1, 0, 1]), "target": torch.tensor([3, 5, 7])}
    params = AffineSelection(SPEC)(obs, choices)
    rotations = np.array([[[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]] for a in yaw])
    for world_net, local_net, call in ((MotionPolicyNet(SPEC), MotionPolicyNet(robot_frame), lambda n: n(obs, choices["action"], params)),
                                       (FlatPolicyNet(SPEC), FlatPolicyNet(robot_frame), lambda n: n(obs))):
        local_net.load_state_dict(world_net.state_dict())
        with torch.no_grad():
            u, u_local = call(world_net).numpy(), call(local_net).numpy()
        assert np.allclose(u[:, :2], np.einsum("bij,bj->bi", rotations, u_local[:, :2]), atol=1e-5)
        assert np.allclose(u[:, 2:], u_local[:, 2:]) and not np.allclose(u[:, :2], u_local[:, :2])


def test_trainer_weighs_the_negative_term():
    from tamp_ocp.data import Dataset
    from tamp_ocp.workers import PolicyTrainer

    def one_row(obs, labels):  # a dataset of one row: every sample is that row
        d = Dataset("d", mix={"optimal": 1.0, "negative": 1.0})
        d.extend(TensorDict({"observation": obs, **{h: v.view(1) for h, v in labels.items()}}, batch_size=[1]),
                 "negative" if labels["action"] == 1 else "optimal")
        return d

    positive = {"action": torch.tensor(0), "object": torch.tensor(1), "target": torch.tensor(0)}
    rejected = {"action": torch.tensor(1), "object": torch.tensor(0), "target": torch.tensor(3)}
    obs, neg_obs = batch(1, seed=1), batch(1, seed=2)
    trainers = {w: PolicyTrainer("task", SPEC, one_row(obs, positive), one_row(neg_obs, rejected),
                              cfg=load_config(["train.batch_size=4", f"train.negative_weight={w}"])) for w in (0.0, 0.3)}
    trainers[0.3].net.load_state_dict(trainers[0.0].net.state_dict())
    net, labels = trainers[0.0].net, {h: v.expand(4) for h, v in positive.items()}
    pos_batch = TensorDict({"observation": obs.expand(4, -1), **labels}, batch_size=[4])
    with torch.no_grad():
        ce = task_loss(SPEC, net(pos_batch["observation"]), labels)
        neg = negative_loss(SPEC, net(neg_obs), {h: v.view(1) for h, v in rejected.items()})
        assert trainers[0.0].loss(pos_batch).item() == pytest.approx(ce.item(), rel=1e-6)
        assert trainers[0.3].loss(pos_batch).item() == pytest.approx(ce.item() + 0.3 * neg.item(), rel=1e-5)


def test_networks_load_from_weights_of_any_width():
    """A checkpoint trained with other hidden widths loads: the widths are read off the weights."""
    obs = batch(3)
    choices = {"action": torch.tensor([0, 1, 2]), "object": torch.tensor([1, 0, 1]), "target": torch.tensor([3, 5, 7])}
    params = AffineSelection(SPEC)(obs, choices)
    for separate in (False, True):
        motion = MotionPolicyNet(SPEC, (32, 16, 8), separate=separate)
        loaded = net_from_weights(SPEC, "motion", motion.state_dict())
        assert len(loaded.nets) == len(motion.nets) and loaded.nets[0][2].out_features == 16
        assert torch.equal(loaded(obs, choices["action"], params), motion(obs, choices["action"], params))
    task, flat = TaskPolicyNet(SPEC, (128,)), FlatPolicyNet(SPEC, (40, 40))
    assert all(torch.equal(a, b) for a, b in zip(net_from_weights(SPEC, "task", task.state_dict())(obs), task(obs)))
    assert torch.equal(net_from_weights(SPEC, "flat", flat.state_dict())(obs), flat(obs))


def test_a_task_ensemble_averages_its_members_logits_and_trains_each_on_its_own():
    """members=K: K bodies drawn apart; the logits are the mean of the members', each member computed here as a
    plain MLP from its own slice of the weights; the trainer's loss is the mean of the members' own losses."""
    from tamp_ocp.data import Dataset
    from tamp_ocp.workers import PolicyTrainer

    torch.manual_seed(0)
    net, obs = TaskPolicyNet(SPEC, (32, 16), members=3), batch(6)
    layers = [m for m in net.bodies if hasattr(m, "weight")]

    def member(k: int) -> tuple[torch.Tensor, ...]:
        x = net.inputs(obs)
        for i, layer in enumerate(layers):
            x = x @ layer.weight[k] + layer.bias[k, 0]
            x = torch.relu(x) if i < len(layers) - 1 else x
        return tuple(torch.split(x, SPEC.logit_sizes(), dim=-1))

    with torch.no_grad():
        by_hand = [member(k) for k in range(3)]
        assert not torch.allclose(by_hand[0][0], by_hand[1][0])  # the members start apart
        for h, head in enumerate(net(obs)):
            assert torch.allclose(head, sum(m[h] for m in by_hand) / 3, atol=1e-6)
        loaded = net_from_weights(SPEC, "task", net.state_dict())
        assert loaded.members == 3 and [m.weight.shape[-1] for m in loaded.bodies if hasattr(m, "weight")] == [32, 16, sum(SPEC.logit_sizes())]
        assert all(torch.equal(a, b) for a, b in zip(loaded(obs), net(obs)))

    labels = {"action": torch.tensor([0, 1, 2, 0, 1, 2]), "object": torch.tensor([1, 0, 1, 0, 1, 0]), "target": torch.tensor([3, 5, 7, 0, 1, 2])}
    rows = Dataset("d", mix={"optimal": 1.0})
    rows.extend(TensorDict({"observation": obs, **labels}, batch_size=[6]), "optimal")
    trainer = PolicyTrainer("task", SPEC, rows, cfg=load_config(["train.batch_size=6", "policy.task_hidden=[32,16]", "policy.task_members=3"]))
    trainer.net.load_state_dict(net.state_dict())
    with torch.no_grad():
        expected = sum(task_loss(SPEC, member(k), labels) for k in range(3)) / 3
        assert trainer.loss(TensorDict({"observation": obs, **labels}, batch_size=[6])).item() == pytest.approx(expected.item(), rel=1e-5)
    with pytest.raises(ValueError, match="members=0"):
        TaskPolicyNet(SPEC, members=0)
    from tamp_ocp.errors import CheckpointMismatch
    with pytest.raises(CheckpointMismatch, match="policy.task_members"):  # a resume with another ensemble size
        PolicyTrainer("task", SPEC, rows, cfg=load_config(["policy.task_hidden=[32,16]"])).load_state(trainer.state())


@pytest.mark.parametrize("separate", [False, True])
def test_a_motion_ensemble_averages_its_members_controls_and_trains_each_on_its_own(separate):
    """members=K: each member's controls computed here as a plain MLP from its slice of the weights (the action's
    own network where separate), rotated to the world; the mean is the ensemble's; the L2 loss is the members'."""
    from tamp_ocp.data import Dataset
    from tamp_ocp.policy.networks import EnsembleLinear
    from tamp_ocp.workers import PolicyTrainer

    torch.manual_seed(1)
    obs = batch(5)
    choices = {"action": torch.tensor([0, 1, 2, 1, 0]), "object": torch.tensor([1, 0, 1, 1, 0]), "target": torch.tensor([3, 5, 7, 0, 2])}
    params = AffineSelection(SPEC)(obs, choices)
    net = MotionPolicyNet(SPEC, (16, 8), separate=separate, members=3)
    single = MotionPolicyNet(SPEC, (16, 8), separate=separate)  # the same inputs, read by one network

    def member(k: int) -> torch.Tensor:
        x = single._inputs(obs, choices["action"], params)
        rows = []
        for b in range(len(obs)):
            layers = [m for m in net.nets[int(choices["action"][b]) if separate else 0] if isinstance(m, EnsembleLinear)]
            y = x[b]
            for i, layer in enumerate(layers):
                y = y @ layer.weight[k] + layer.bias[k, 0]
                y = torch.relu(y) if i < len(layers) - 1 else y
            rows.append(y)
        return single.to_world(obs, torch.stack(rows))

    with torch.no_grad():
        by_hand = torch.stack([member(k) for k in range(3)])
        assert torch.allclose(net.member_controls(obs, choices["action"], params), by_hand, atol=1e-6)
        assert torch.allclose(net(obs, choices["action"], params), by_hand.mean(0), atol=1e-6)
        assert not torch.allclose(by_hand[0], by_hand[1])
        loaded = net_from_weights(SPEC, "motion", net.state_dict())
        assert loaded.members == 3 and loaded.separate == separate
        assert torch.equal(loaded(obs, choices["action"], params), net(obs, choices["action"], params))
        one = net(obs[0], choices["action"][0], params[0])  # an unbatched step, as the env's rollout gives it
        assert one.shape == (SPEC.control_dim,) and torch.allclose(one, by_hand.mean(0)[0], atol=1e-6)

    controls = torch.randn(5, SPEC.control_dim)
    rows = Dataset("d", mix={"optimal": 1.0})
    rows.extend(TensorDict({"observation": obs, "control": controls, **choices}, batch_size=[5]), "optimal")
    trainer = PolicyTrainer("motion", SPEC, rows, separate=separate,
                            cfg=load_config(["train.batch_size=5", "policy.motion_hidden=[16,8]", "policy.motion_members=3"]))
    trainer.net.load_state_dict(net.state_dict())
    with torch.no_grad():
        expected = sum(motion_loss(by_hand[k], controls) for k in range(3)) / 3
        got = trainer.loss(TensorDict({"observation": obs, "control": controls, **choices}, batch_size=[5]))
        assert got.item() == pytest.approx(expected.item(), rel=1e-5)


def test_stage2_sees_fine_scaled_parameters_when_asked():
    """param_fine_scale adds tanh(params / s) to stage 2's input: the same first layer as a hand-built input."""
    import dataclasses

    assert SPEC.param_fine_scale == 0.5  # pick2d's default
    fine, coarse = SPEC, dataclasses.replace(SPEC, param_fine_scale=None)
    net = MotionPolicyNet(fine, (16,))
    obs, action, params = batch(3), torch.tensor([0, 1, 2]), torch.tensor([[0.1, -0.2], [3.0, 0.0], [-0.4, 0.7]])
    x = torch.cat([obs / torch.tensor(SPEC.obs_scale), torch.nn.functional.one_hot(action, 3).float(), params / SPEC.param_scale,
                   torch.tanh(params / 0.5)], -1)
    assert net.nets[0][0].in_features == x.shape[-1] == MotionPolicyNet(coarse).nets[0][0].in_features + 2
    assert torch.allclose(net(obs, action, params), net.to_world(obs, net.nets[0](x)), atol=1e-6)


def test_task_net_sees_fine_scaled_displacements():
    """obs_fine_scale appends tanh(obs_i / s_i) of pick2d's gripper→object and object→target entries to the task
    net's input (the same first layer as a hand-built input), and to no other network's."""
    import dataclasses

    sl = observation_slices(2)
    fine_index = [*range(sl["grip_to_obj"].start, sl["grip_to_obj"].stop), *range(sl["obj_to_targ"].start, sl["obj_to_targ"].stop)]
    assert SPEC.fine_indices() == fine_index and {SPEC.obs_fine_scale[i] for i in fine_index} == {0.5}
    assert SPEC.task_input_dim() == SPEC.obs_dim + 8
    obs = batch(3)
    x = torch.cat([obs / torch.tensor(SPEC.obs_scale), torch.tanh(obs[:, fine_index] / 0.5)], -1)
    task = TaskPolicyNet(SPEC, (16,))
    assert torch.allclose(torch.cat(task(obs), -1), task.body(x), atol=1e-6)
    coarse = dataclasses.replace(SPEC, obs_fine_scale=None)
    assert task.body[0].in_features == TaskPolicyNet(coarse).body[0].in_features + 8
    assert MotionPolicyNet(SPEC).nets[0][0].in_features == MotionPolicyNet(coarse).nets[0][0].in_features
    assert FlatPolicyNet(SPEC).net[0].in_features == FlatPolicyNet(coarse).net[0].in_features == SPEC.obs_dim
    with pytest.raises(ValueError, match="obs_fine_scale has 2 entries"):
        dataclasses.replace(SPEC, obs_fine_scale=(0.5, 0.5))


def test_trainer_blames_the_culprit_heads_when_asked():
    """negative_blame='culprit' uses the D_neg row's <head>_culprit columns; 'choice' ignores them."""
    from tamp_ocp.data import Dataset
    from tamp_ocp.workers import PolicyTrainer

    positive = {"action": torch.tensor([0]), "object": torch.tensor([1]), "target": torch.tensor([0])}
    rejected = {"action": torch.tensor([1]), "object": torch.tensor([1]), "target": torch.tensor([3])}
    blame = culprit_heads(SPEC, {h: int(v) for h, v in positive.items()}, {h: int(v) for h, v in rejected.items()})
    obs, neg_obs = batch(1, seed=1), batch(1, seed=2)
    d_task, d_neg = Dataset("D_task"), Dataset("D_neg", mix={"negative": 1.0})
    d_task.extend(TensorDict({"observation": obs, **positive}, batch_size=[1]))
    d_neg.extend(TensorDict({"observation": neg_obs, **rejected, **{f"{h}_culprit": torch.tensor([v]) for h, v in blame.items()}},
                            batch_size=[1]), "negative")
    trainers = {b: PolicyTrainer("task", SPEC, d_task, d_neg, cfg=load_config(["train.batch_size=2", "train.negative_weight=1.0",
                                                                          f"train.extensions.negative_blame={b}"]))
                for b in ("choice", "culprit")}
    trainers["culprit"].net.load_state_dict(trainers["choice"].net.state_dict())
    net, pos = trainers["choice"].net, TensorDict({"observation": obs.expand(2, -1), **{h: v.expand(2) for h, v in positive.items()}}, batch_size=[2])
    with torch.no_grad():
        ce = task_loss(SPEC, net(pos["observation"]), {h: pos[h] for h in SPEC.heads})
        whole = negative_loss(SPEC, net(neg_obs), rejected)
        blamed = negative_loss(SPEC, net(neg_obs), rejected, {h: torch.tensor([v]) for h, v in blame.items()})
        assert trainers["choice"].loss(pos).item() == pytest.approx((ce + whole).item(), rel=1e-5)
        assert trainers["culprit"].loss(pos).item() == pytest.approx((ce + blamed).item(), rel=1e-5)
    assert blamed.item() != pytest.approx(whole.item())


def test_trainer_steps_at_its_learning_rate_and_keeps_it_on_resume():
    """Adam's first step moves every weight with a gradient by about lr (|m̂ / √v̂| = 1): the rate given is the
    rate used; a trainer built with another rate that loads the first one's state (a resume) steps at its own."""
    from tamp_ocp.data import Dataset
    from tamp_ocp.workers import PolicyTrainer

    d_task = Dataset("D_task")
    d_task.extend(TensorDict({"observation": batch(4), "action": torch.tensor([0, 1, 2, 0]), "object": torch.tensor([1, 0, 1, 0]),
                              "target": torch.tensor([3, 5, 7, 1])}, batch_size=[4]))

    def largest_move(trainer) -> float:
        before = [p.detach().clone() for p in trainer.net.parameters()]
        trainer.step(1)
        return max(float((p.detach() - b).abs().max()) for p, b in zip(trainer.net.parameters(), before))

    assert PolicyTrainer("task", SPEC, d_task, cfg=load_config()).lr == 2e-4  # Appendix A
    first = PolicyTrainer("task", SPEC, d_task, cfg=load_config(["train.batch_size=4", "policy.task_lr=1e-3"]))
    assert largest_move(first) == pytest.approx(1e-3, rel=1e-3)
    resumed = PolicyTrainer("task", SPEC, d_task, cfg=load_config(["train.batch_size=4", "policy.task_lr=3e-4"]))
    resumed.load_state(first.state())
    assert [g["lr"] for g in resumed.optimizer.param_groups] == [3e-4]
    assert largest_move(resumed) <= 3e-4 * 1.01


def test_spec_differences_name_what_a_checkpoint_was_trained_without():
    """A checkpoint saved before obs_fine_scale existed differs from today's pick2d spec in that field alone; the
    inline runtime's resume check names it, with the fix. One saved before the removed input options went carries
    their fields unset: it reads back as today's spec; one that set them is refused by name."""
    import dataclasses

    from tamp_ocp.errors import CheckpointMismatch
    from tamp_ocp.policy import spec_differences
    from tamp_ocp.runtime.inline import check_resumable

    current = DOMAIN.policy_spec()
    old = {k: v for k, v in dataclasses.asdict(SPEC).items() if k != "obs_fine_scale"}
    assert spec_differences(current, current) == [] and spec_differences(dataclasses.asdict(SPEC), current) == []
    assert spec_differences(old, current) == ["obs_fine_scale"]
    with pytest.raises(CheckpointMismatch, match="obs_fine_scale differ.*fix: use the code and the configuration it was trained with"):
        check_resumable("RUN", old, current)
    assert PolicySpec.from_saved(current) == SPEC
    with pytest.raises(CheckpointMismatch, match="fields this code does not know: obs_tests.*fix: use the code and the configuration"):
        PolicySpec.from_saved({**current, "obs_tests": ()})


def test_trainer_publishes_the_moving_average_of_its_weights():
    """With ema_decay the published weights are w̄_1 = w_1, w̄_k = d·w̄_{k-1} + (1 − d)·w_k over the raw weights
    after each step (recomputed here by hand); a checkpoint's policy reads the average, a resumed trainer continues
    it, and a run checkpoint written without one starts it from the trained weights."""
    from tamp_ocp.data import Dataset
    from tamp_ocp.runtime.evaluation import policy_from_checkpoint
    from tamp_ocp.workers import PolicyTrainer, published_weights

    d_task = Dataset("D_task")
    d_task.extend(TensorDict({"observation": batch(4), "action": torch.tensor([0, 1, 2, 0]), "object": torch.tensor([1, 0, 1, 0]),
                              "target": torch.tensor([3, 5, 7, 1])}, batch_size=[4]))
    decay = 0.9
    averaged = load_config(["train.batch_size=4", "policy.task_lr=1e-2", f"train.extensions.ema_decay={decay}"])
    trainer = PolicyTrainer("task", SPEC, d_task, cfg=averaged)
    expected = None
    for _ in range(5):
        trainer.step(1)
        raw = {k: v.detach().clone() for k, v in trainer.net.state_dict().items()}
        expected = raw if expected is None else {k: decay * expected[k] + (1 - decay) * raw[k] for k in raw}
    published = trainer.weights()
    assert all(torch.allclose(published[k], expected[k], atol=1e-6) for k in expected)
    assert not all(torch.allclose(published[k], raw[k]) for k in raw)  # the average lags the last iterate

    state = trainer.state()
    assert all(torch.equal(published_weights(state)[k], published[k]) for k in published)
    checkpoint = {"policy": "hierarchical", "spec": SPEC.__dict__, "trainers": {"task": state, "motion": {"net": MotionPolicyNet(SPEC).state_dict()}}}
    with torch.no_grad():
        logits = policy_from_checkpoint(checkpoint)(TensorDict({"observation": batch(3)}, batch_size=[3]))["plan", "action_logits"]
        average_net, raw_net = net_from_weights(SPEC, "task", expected), net_from_weights(SPEC, "task", raw)
        assert torch.allclose(logits, average_net(batch(3))[0], atol=1e-5) and not torch.allclose(logits, raw_net(batch(3))[0], atol=1e-5)
    resumed = PolicyTrainer("task", SPEC, d_task, cfg=averaged)
    resumed.load_state(state)
    resumed.step(1)
    raw = resumed.net.state_dict()
    assert all(torch.allclose(resumed.weights()[k], decay * expected[k] + (1 - decay) * raw[k], atol=1e-6) for k in raw)

    from_plain = PolicyTrainer("task", SPEC, d_task, cfg=averaged)
    from_plain.load_state(PolicyTrainer("task", SPEC, d_task, cfg=load_config(["train.batch_size=4", "policy.task_lr=1e-2"])).state())
    assert all(torch.equal(from_plain.weights()[k], v) for k, v in from_plain.net.state_dict().items())

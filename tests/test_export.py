"""robomimic-format export (python -m tamp_ocp.data.export): a TAMP expert's robosuite demonstration and saved pick2d
policy rollouts in robomimic's layout; robosuite's states, set in a robosuite PickPlace made from the file's own
env_args (as robomimic's EnvRobosuite.reset_to does), give back the stored observations."""

import json

import h5py
import numpy as np
import pytest

from tamp_ocp.data.export import ExportError, export, main
from tamp_ocp.domains import make_domain
from tamp_ocp.domains.robosuite import RobosuiteOcpParams
from tamp_ocp.ocp.solvers import SqpOptions
from tamp_ocp.tamp import TampExpert, write_run
from tamp_ocp.task import FastDownwardPlanner

SMALL = RobosuiteOcpParams(knot_steps=5, descend_knots=3, close_knots=2, lift_knots=3, open_knots=2, retreat_knots=3,
                           hold_knots=1, min_move_knots=4, max_move_knots=9)


def test_a_robosuite_demonstration_exports_in_robomimics_layout_and_its_states_replay_in_robosuite(tmp_path):
    import robosuite as suite

    domain = make_domain("robosuite", n_objects=1, ocp=SMALL)
    sim = domain.make_sim()
    problem = domain.sample_problem(3)
    result = TampExpert(domain, FastDownwardPlanner(timeout_s=20), solver_options=SqpOptions(**domain.solver_defaults)).solve(sim, problem)
    assert result.success
    write_run(tmp_path / "plan", result, domain, problem)
    summary = export([tmp_path / "plan"], tmp_path / "demos.hdf5", valid=0.0)
    assert summary == {"demos": 1, "total": summary["total"], "successes": 1} and summary["total"] > 20
    with h5py.File(tmp_path / "demos.hdf5", "r") as f:
        data, demo = f["data"], f["data/demo_0"]
        n = int(demo.attrs["num_samples"])
        assert data.attrs["total"] == n and demo["actions"].shape == (n, 8) and demo["states"].shape[0] == n
        assert demo["rewards"][-1] == 1.0 and demo["rewards"][0] == 0.0 and demo["dones"][-1] == 1.0 and demo["dones"][:-1].sum() == 0
        assert [m.decode() for m in f["mask/train"]] == ["demo_0"] and len(f["mask/valid"]) == 0
        args = json.loads(data.attrs["env_args"])
        assert args["env_name"] == "PickPlace" and args["type"] == 1
        env = suite.make("PickPlace", **args["env_kwargs"])  # robosuite's own env, not tamp_ocp's simulator
        env.reset()
        for t in (0, n // 2, n - 1):
            env.sim.set_state_from_flattened(demo["states"][t])
            env.sim.forward()
            env._get_observations(force_update=True)  # robosuite's object sensors read the hand's pose from its cache
            obs = env._get_observations(force_update=True)
            for key in ("robot0_joint_pos", "robot0_eef_pos", "robot0_gripper_qpos", "object-state"):
                assert np.allclose(obs[key], demo[f"obs/{key}"][t], atol=1e-6), (key, t)
        assert "<mujoco" in demo.attrs["model_file"]
        env.close()
    assert result.trajectory.shape[0] == n + 1  # a state before every action and after the last


def test_saved_policy_rollouts_export_and_bad_sources_are_named(tmp_path):
    import torch
    from tensordict.nn import TensorDictModule

    from tamp_ocp.runtime.evaluation import evaluate

    domain = make_domain("pick2d", n_objects=1)
    drive = torch.tensor([0.5, 0.5, 0.0, 0.0])
    policy = TensorDictModule(lambda obs: drive.expand(obs.shape[:-1] + (4,)), in_keys=["observation"], out_keys=["action"])
    evaluate(domain, policy, [domain.sample_problem(s) for s in (11, 12, 13)], max_steps=20, progress=False, record=3, record_dir=tmp_path / "r")
    assert main([str(tmp_path / "r"), "--out", str(tmp_path / "p.hdf5"), "--valid", "0.34"]) == 0
    with h5py.File(tmp_path / "p.hdf5", "r") as f:
        assert f["data"].attrs["total"] == 60 and len(f["data"]) == 3
        assert [m.decode() for m in f["mask/valid"]] == ["demo_2"] and len(f["mask/success"]) == 0
        demo = f["data/demo_0"]
        assert np.allclose(demo["actions"][:], drive.numpy()) and demo["obs/tamp_ocp_observation"].shape == (20, domain.observation_size)
        sim = domain.make_sim()  # each state rebuilds the observation stored beside it
        with np.load(tmp_path / "r" / "rollout_11.npz") as z:
            state = domain.reset(sim, domain.problem_from_configuration(demo["states"][5], z["goal"]))
        assert np.allclose(domain.observe_state(domain.read_state(sim)), demo["obs/tamp_ocp_observation"][5], atol=1e-5)
    with pytest.raises(ExportError, match="neither a mode=plan run"):
        export([tmp_path], tmp_path / "x.hdf5")
    assert not (tmp_path / "x.hdf5").exists() and state is not None

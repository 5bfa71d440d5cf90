"""Demonstrations in robomimic's hdf5 layout: ``python -m tamp_ocp.data.export SRC [SRC ...] --out demos.hdf5``.

Each SRC is a ``run.py mode=plan`` run folder (``trajectory.npz`` + ``result.json``: the TAMP expert's demonstration),
a folder of such folders, or a folder of saved policy rollouts (``rollout_*.npz``: ``mode=eval eval.record=K``, a run's
``rollouts/latest`` or ``rollouts/live``). Every episode becomes one ``data/demo_<i>`` (robomimic's layout):

- ``states`` (T, S): robosuite's flattened MuJoCo state before each action, ``[time, qpos, qvel]`` as
  ``env.sim.get_state().flatten()`` gives it, so ``env.sim.set_state_from_flattened`` replays it (pick2d: the domain's
  flat configuration, tamp_ocp's own, as robomimic has no dm_control environment);
- ``actions`` (T, A): the controls sent (robosuite: the 7 joint velocities scaled to [−1, 1] and the gripper);
- ``rewards`` (T,): 1 where the domain's success test holds after the action, else 0; ``dones`` (T,): 1 at the last;
- ``obs/<key>`` (T, ...): robosuite's own observations of each state (``robot0_joint_pos``, ``robot0_eef_pos``,
  ``object-state``, ...), and ``obs/tamp_ocp_observation``, the report's observation the policies read;
- attributes ``num_samples``, ``model_file`` (the MJCF of the robosuite model), ``source`` (planner or policy),
  ``success`` and ``src`` (the file it came from).

``data`` has the attributes ``total`` (samples) and ``env_args`` (JSON: ``env_name`` PickPlace, ``type`` 1, robomimic's
robosuite type, and the ``env_kwargs`` robosuite.make takes; tamp_ocp also turns the robot base's contacts off, which
only matters to a re-simulation of the actions, not to a replay of the states). ``mask/train`` and ``mask/valid``
split the demos (``--valid`` of them, the last ones), ``mask/success`` lists the successful ones. The file is written
to a temporary name and renamed, so a killed export leaves no half file."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

ROBOSUITE_TYPE = 1  # robomimic.envs.env_base.EnvType.ROBOSUITE_TYPE


class ExportError(Exception):
    """A source that is not an episode; the message names it and what would be."""


def episodes(src: str | Path) -> list[dict]:
    """The episodes in ``src`` (module docstring), each {states (T + 1, C) the domain's configurations, actions (T, c),
    goal (n,), success, source, src, meta (domain, n_objects, objects)}."""
    src = Path(src)
    if (src / "trajectory.npz").is_file() and (src / "result.json").is_file():
        result = json.loads((src / "result.json").read_text())
        with np.load(src / "trajectory.npz", allow_pickle=False) as z:
            if "states" not in z.files:
                raise ExportError(f"{src}: trajectory.npz has no states (written by an older tamp_ocp); run `python run.py mode=plan` again")
            states, actions, goal = z["states"], z["commands"], z["goal"]
        meta = {"domain": result["domain"], "n_objects": int(result["n_objects"]), "objects": result.get("objects") or []}
        return [{"states": states, "actions": actions, "goal": goal, "success": bool(result["success"]), "source": "planner", "src": str(src),
                 "meta": meta}]
    rollouts = sorted(src.glob("rollout_*.npz"))
    if rollouts:
        out = []
        for path in rollouts:
            with np.load(path, allow_pickle=False) as z:
                if "actions" not in z.files:
                    raise ExportError(f"{path}: a rollout without actions (written by an older tamp_ocp); record it again")
                meta = json.loads(str(z["meta"]))
                out.append({"states": z["configurations"], "actions": z["actions"], "goal": z["goal"], "success": bool(z["success"]), "source": "policy",
                            "src": str(path), "meta": {"domain": meta["domain"], "n_objects": int(meta["n_objects"]),
                                                       "objects": meta.get("objects") or []}})
        return out
    runs = sorted(p.parent for p in src.glob("*/result.json"))
    if runs:
        return [e for run in runs for e in episodes(run)]
    raise ExportError(f"{src}: neither a mode=plan run (trajectory.npz + result.json), a folder of them, nor a folder of rollout_*.npz")


def _domain(meta: dict):
    from tamp_ocp.domains import make_domain

    if meta["domain"] == "robosuite":
        return make_domain("robosuite", objects=meta["objects"])
    return make_domain(meta["domain"], n_objects=meta["n_objects"])


def robosuite_obs(env) -> dict[str, np.ndarray]:
    """robosuite's own observations of the simulator's current state (every non-image key). Two forced updates: the
    object sensors read the hand's pose from robosuite's observation cache, which the first update after a state is
    set still holds from before it (the object-state of PickPlace moved by 0.18 between the first and second update
    of one state, not at all after)."""
    env._get_observations(force_update=True)
    return {k: np.asarray(v) for k, v in env._get_observations(force_update=True).items() if not k.endswith("image")}


def demo_arrays(domain, sim, episode: dict) -> dict:
    """The datasets of one demo group: states, actions, rewards, dones and obs/* (module docstring)."""
    configurations, actions = np.asarray(episode["states"], float), np.asarray(episode["actions"], float)
    if len(configurations) != len(actions) + 1:
        raise ExportError(f"{episode['src']}: {len(configurations)} states for {len(actions)} actions (it needs one more state)")
    goal = np.asarray(episode["goal"])
    obs: dict[str, list] = {"tamp_ocp_observation": []}
    states, success = [], []
    for t, c in enumerate(configurations):
        state = domain.reset(sim, domain.problem_from_configuration(c, goal))
        success.append(domain.success(state))
        if t == len(actions):
            break
        obs["tamp_ocp_observation"].append(domain.observe_state(domain.read_state(sim)))
        if domain.name == "robosuite":
            env = sim.env
            states.append(np.r_[t * domain.control_dt, env.sim.data.qpos, env.sim.data.qvel])
            for k, v in robosuite_obs(env).items():
                obs.setdefault(k, []).append(v)
        else:
            states.append(c)
    rewards = np.array(success[1:], dtype=float)
    dones = np.zeros(len(actions))
    dones[-1] = 1.0
    return {"states": np.array(states), "actions": actions, "rewards": rewards, "dones": dones,
            "obs": {k: np.array(v) for k, v in obs.items()}}


def export(sources: list[str | Path], out: str | Path, valid: float = 0.1) -> dict:
    """Write every episode of ``sources`` to ``out`` (robomimic's layout); returns {demos, total, successes}."""
    import h5py

    found = [e for src in sources for e in episodes(src)]
    if not found:
        raise ExportError(f"no episodes in {', '.join(map(str, sources))}")
    metas = {json.dumps(e["meta"], sort_keys=True) for e in found}
    if len(metas) > 1:
        raise ExportError(f"episodes of more than one domain or object set: {sorted(metas)}; export each to its own file")
    domain = _domain(found[0]["meta"])
    sim = domain.make_sim()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    total, names = 0, []
    with h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        for i, e in enumerate(found):
            arrays = demo_arrays(domain, sim, e)
            g = data.create_group(f"demo_{i}")
            for key in ("states", "actions", "rewards", "dones"):
                g.create_dataset(key, data=arrays[key])
            for key, value in arrays["obs"].items():
                g.create_dataset(f"obs/{key}", data=value)
            g.attrs["num_samples"] = len(arrays["actions"])
            g.attrs.update({"source": e["source"], "success": e["success"], "src": e["src"]})
            if domain.name == "robosuite":
                g.attrs["model_file"] = sim.env.sim.model.get_xml()
            total += len(arrays["actions"])
            names.append(f"demo_{i}")
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(env_args(domain))
        n_valid = int(round(valid * len(names))) if len(names) > 1 else 0
        for key, demos in (("train", names[:len(names) - n_valid]), ("valid", names[len(names) - n_valid:]),
                           ("success", [n for n, e in zip(names, found) if e["success"]])):
            f.create_dataset(f"mask/{key}", data=np.array(demos, dtype="S"))
    os.replace(tmp, out)
    if hasattr(sim, "close"):
        sim.close()
    return {"demos": len(names), "total": total, "successes": sum(e["success"] for e in found)}


def env_args(domain) -> dict:
    """robomimic's ``env_args``: the robosuite environment the states replay in; for pick2d, tamp_ocp's own domain."""
    if domain.name == "robosuite":
        from tamp_ocp.domains.robosuite.sim import env_kwargs

        return {"env_name": "PickPlace", "type": ROBOSUITE_TYPE, "env_kwargs": env_kwargs(tuple(domain.names))}
    return {"env_name": f"tamp_ocp.{domain.name}", "type": None, "env_kwargs": {"n_objects": domain.n_objects}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tamp_ocp.data.export", description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="+", help="mode=plan run folders, folders of them, or folders of rollout_*.npz")
    ap.add_argument("--out", required=True, help="the hdf5 file to write")
    ap.add_argument("--valid", type=float, default=0.1, help="fraction of the demos in mask/valid (the last ones)")
    args = ap.parse_args(argv)
    try:
        summary = export(args.sources, args.out, args.valid)
    except ExportError as e:
        raise SystemExit(f"error: {e}") from None
    print(f"wrote {args.out}: {summary['demos']} demos ({summary['successes']} successful), {summary['total']} samples")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

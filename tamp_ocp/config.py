"""Turn a Hydra/OmegaConf config into tamp_ocp objects, checking every choice against its registry."""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from tamp_ocp.data import CAPACITY
from tamp_ocp.domains import make_domain
from tamp_ocp.errors import ConfigError
from tamp_ocp.ocp import SOLVERS
from tamp_ocp.task import make_planner
from tamp_ocp.tamp import TampExpert, solver_options
from tamp_ocp.workers.planner_labels import LABEL_TIES
from tamp_ocp.workers.queues import TIES
from tamp_ocp.workers.rollouts import checked_free_rollouts, checked_shove_tolerance

MODES = ("plan", "train", "eval")
FEEDBACK = ("none", "motion", "task", "full")
POLICIES = ("hierarchical", "flat")


def _plain(cfg) -> dict:
    try:
        from omegaconf import OmegaConf

        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    except Exception:
        return dict(cfg)


# pick2d's observation options that measured no gain and were removed: conf/domain/pick2d.yaml and the
# .hydra/config.yaml of past runs (which bench refit reads) still carry them, off (false or null)
RETIRED_DOMAIN_KEYS = ("predicate_inputs", "motion_fine_inputs", "task_inputs")


def build_domain(cfg: Any):
    """The domain of a config's ``domain`` section (its ``name`` and the domain's keyword arguments); a
    :data:`RETIRED_DOMAIN_KEYS` key is dropped while off and refused when set."""
    d = dict(_plain(cfg)["domain"])
    for key in RETIRED_DOMAIN_KEYS:
        value = d.pop(key, None)
        if value not in (None, False, {}):
            raise ConfigError(f"domain.{key}", value, "false or null (the option was removed: it measured no gain)",
                              hint=f"drop the domain.{key} override")
    return make_domain(d.pop("name"), **d)


def build_expert(cfg: Any):
    """(domain, expert) from a config with ``domain``, ``planner``, ``ocp`` and ``tamp`` sections."""
    cfg = _plain(cfg)
    domain = build_domain(cfg)
    p = dict(cfg["planner"])
    planner = make_planner(p.pop("name"), **p)
    o = dict(cfg["ocp"])
    solver = o.pop("solver")
    if solver not in SOLVERS:
        raise ConfigError("ocp.solver", solver, SOLVERS)
    options = solver_options(domain, solver, o.get("options"))
    tamp = cfg.get("tamp", {}) or {}
    expert = TampExpert(domain, planner, solver=solver, solver_options=options, max_replans=int(tamp.get("max_replans", 5)))
    return domain, expert


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ConfigError("mode", mode, MODES)
    return mode


def switch_margin(cfg: Any) -> float:
    """``eval.switch_margin`` (nats, ≥ 0; missing: 0): the hysteresis of the evaluated task policy
    (:class:`~tamp_ocp.policy.CommittedChoose`); 0 is the report's argmax at every step."""
    given = (cfg.get("eval") or {}).get("switch_margin")
    try:
        margin = float(given or 0.0)
    except (TypeError, ValueError):
        margin = math.nan
    if not 0.0 <= margin < math.inf:
        raise ConfigError("eval.switch_margin", given, "a number of nats ≥ 0",
                          hint="0: the task policy's argmax at every step (the report); e.g. 1.0: keep the last choice unless the new one is e times likelier")
    return margin


def separate_motion_nets(cfg: Any, domain) -> bool:
    """``policy.separate_motion_nets``: one stage-2 net per action (True) or one conditioned on it; null: the domain's
    choice (Appendix A: conditioned for pick2d, one per action for robosuite)."""
    separate = cfg["policy"].get("separate_motion_nets")
    return bool(getattr(domain, "separate_motion_nets", False) if separate is None else separate)


def build_runtime(cfg: Any, domain, expert, out_dir):
    """The training runtime of ``cfg.runtime`` (inline only, for now)."""
    from tamp_ocp.runtime import RUNTIMES, InlineRuntime

    cfg = _plain(cfg)
    if cfg["runtime"]["name"] not in RUNTIMES:
        raise ConfigError("runtime", cfg["runtime"]["name"], RUNTIMES)
    if cfg["feedback"]["name"] not in FEEDBACK:
        raise ConfigError("feedback", cfg["feedback"]["name"], FEEDBACK)
    if cfg["policy"]["name"] not in POLICIES:
        raise ConfigError("policy", cfg["policy"]["name"], POLICIES)
    if cfg["policy"]["name"] == "flat" and cfg["feedback"]["name"] != "none":
        # said, not dropped: a flat run asked for feedback would otherwise train as feedback=none under another name
        raise ConfigError("feedback", cfg["feedback"]["name"], "none while policy=flat",
                          hint="the flat baseline takes no feedback (structured rollouts need π_task, the OCP warm start a π_motion "
                               "rollout): use feedback=none with policy=flat, or policy=hierarchical")
    t = cfg["train"]
    separate = separate_motion_nets(cfg, domain)
    hidden = {k: tuple(int(w) for w in cfg["policy"][f"{k}_hidden"]) for k in ("task", "motion", "flat") if cfg["policy"].get(f"{k}_hidden")}
    lr = {k: float(cfg["policy"][f"{k}_lr"]) for k in ("task", "motion", "flat") if cfg["policy"].get(f"{k}_lr") is not None}
    members = {k: cfg["policy"].get(f"{k}_members", 1) for k in ("task", "motion")}
    for k, n in members.items():
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"policy.{k}_members", n, "an integer ≥ 1", hint=f"1: one {k} network (the report); e.g. 2 for an ensemble of 2")
    for k, v in lr.items():
        if not v > 0:
            raise ConfigError(f"policy.{k}_lr", v, "a learning rate > 0", hint="null keeps Appendix A's 2e-4")
    ema_decay = None if t.get("ema_decay") is None else float(t["ema_decay"])
    if ema_decay is not None and not 0.0 <= ema_decay < 1.0:
        raise ConfigError("train.ema_decay", ema_decay, "a decay in [0, 1)", hint="e.g. 0.999 (an average over about 1000 steps), or null for none")
    capacity = int(t.get("dataset_capacity", CAPACITY))
    if capacity < 1:
        raise ConfigError("train.dataset_capacity", capacity, "an integer ≥ 1 (rows per source)", hint=f"e.g. {CAPACITY}")
    ties = str(t.get("q_task_ties", "oldest"))
    if ties not in TIES:
        raise ConfigError("train.q_task_ties", ties, TIES, hint="newest: the planners answer the latest policies' states first")
    shove_tolerance = t.get("shove_tolerance")
    shove_tolerance = checked_shove_tolerance(domain, None if shove_tolerance is None else float(shove_tolerance))
    free_rollouts = checked_free_rollouts(t.get("free_rollouts", 0.0), bool(t.get("planner_labels", False)))
    label_ties = str(t.get("planner_label_ties", "followed"))
    if label_ties not in LABEL_TIES:
        raise ConfigError("train.planner_label_ties", label_ties, LABEL_TIES,
                          hint="planner: a rollout step keeps the action followed only where it is the planner's own first action")
    # what both runtimes take from the same keys
    common = dict(policy=cfg["policy"]["name"], feedback=cfg["feedback"]["name"], seed=int(cfg["seed"]), batch_size=int(t["batch_size"]),
                  train_steps=int(t["steps_per_iteration"]), deviation_weight=float(t["deviation_weight"]), separate_motion_nets=separate,
                  p_new=float(t["p_new"]), temperature=float(t.get("temperature", 1.0)), eta=float(t.get("eta", 0.5)),
                  rollout_max_steps=int(t.get("rollout_max_steps", 300)), random_task_feedback=bool(cfg["feedback"].get("random", False)),
                  negative_weight=float(t.get("negative_weight", 1.0)), recovery_pushes=int(t.get("recovery_pushes", 0)), hidden=hidden, lr=lr,
                  negative_blame=str(t.get("negative_blame", "choice")), planner_labels=bool(t.get("planner_labels", False)),
                  planner_label_ties=label_ties, free_rollouts=free_rollouts, task_mix=t.get("task_mix"),
                  checkpoint_every_s=float(t["checkpoint_every_s"]), snapshot_every_s=t.get("snapshot_every_s"), ema_decay=ema_decay,
                  shove_tolerance=shove_tolerance, q_task_ties=ties, dataset_capacity=capacity,
                  task_members=members["task"], motion_members=members["motion"])
    if cfg["runtime"]["name"] == "ray":
        from tamp_ocp.runtime.ray_runtime import RayRuntime

        r = cfg["runtime"]
        return RayRuntime(functools.partial(build_expert, cfg), domain, out_dir, motion_workers=int(r["motion_workers"]),
                          task_workers=int(r["task_workers"]), address=r.get("address"), num_cpus=r.get("num_cpus"),
                          round_s=float(r["round_s"]), rollout_workers=int(r.get("rollout_workers", 1)),
                          plans_ahead=int(r.get("plans_ahead", 2)), trainer_niceness=int(r.get("trainer_niceness", 0)), **common)
    torch.set_num_threads(int(cfg["runtime"].get("torch_threads", 1)))
    return InlineRuntime(domain, expert, out_dir, rollout_every=int(t.get("rollout_every", 1)), **common)

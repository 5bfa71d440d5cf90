"""From conf/ to tamp_ocp objects: the schema registered in Hydra's ConfigStore, the composed config turned into
:class:`~tamp_ocp.schema.Config`, and the builders of the domain, the TAMP expert and the runtime.

``run.py`` composes through ``@hydra.main``; Python code and tests compose the same files with
:func:`load_config`. Hydra's own errors (an unknown key, a wrong type, an unknown group option or experiment) are
turned into :class:`~tamp_ocp.errors.ConfigError` naming the key and the valid choices by :func:`explain`.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Sequence

import torch

from tamp_ocp import schema
from tamp_ocp.domains import make_domain
from tamp_ocp.errors import ConfigError
from tamp_ocp.runtime.run_dir import check_run_dir
from tamp_ocp.schema import Config
from tamp_ocp.tamp import TampExpert, solver_options
from tamp_ocp.task import make_planner
from tamp_ocp.workers.labels import labelled_problems
from tamp_ocp.workers.rollouts import checked_shove_tolerance

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
# ConfigStore name → schema: the root, and each group's base that its YAML options start from (conf/<group>/*.yaml)
BASES = {"domain": {"base_pick2d": schema.Pick2DConfig, "base_robosuite": schema.RobosuiteConfig},
         "planner": {"base_planner": schema.PlannerConfig}, "ocp": {"base_ocp": schema.OcpConfig},
         "feedback": {"base_feedback": schema.FeedbackConfig}, "part2": {"base_part2": schema.Part2Config},
         "policy": {"base_policy": schema.PolicyConfig},
         "runtime": {"base_inline": schema.InlineConfig, "base_ray": schema.RayConfig}}


def register_configs() -> None:
    """Register the schema in Hydra's ConfigStore (idempotent): ``base_config`` and every group's ``base_*``."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    store.store(name="base_config", node=Config)
    for group, bases in BASES.items():
        for name, node in bases.items():
            store.store(group=group, name=name, node=node)


def to_config(cfg) -> Config:
    """The composed DictConfig as :class:`Config` (every ``__post_init__`` check runs here)."""
    from omegaconf import OmegaConf

    config = OmegaConf.to_object(cfg)
    if not isinstance(config, Config) or config.domain is None or config.runtime is None:
        raise ConfigError("defaults", type(config).__name__, "a config composed from conf/config.yaml",
                          hint="compose through run.py or tamp_ocp.config.load_config")
    return config


def load_config(overrides: Sequence[str] = (), config_name: str = "config") -> Config:
    """The config ``python run.py OVERRIDES`` runs, composed from conf/ (e.g. ``["+experiment=pick2d_2obj"]``)."""
    from hydra import compose, initialize_config_dir

    register_configs()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            return to_config(compose(config_name, overrides=list(overrides)))
    except ConfigError:
        raise
    except Exception as e:
        explained = explain(e)
        if explained is None:
            raise
        raise explained from e


def explain(exc: BaseException) -> ConfigError | None:
    """Hydra's or OmegaConf's composition error as a ConfigError naming the key and what is valid (None: not one)."""
    from hydra.errors import MissingConfigException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, ValidationError

    if isinstance(exc, ConfigError):
        return exc
    if isinstance(exc, MissingConfigException):
        found = re.search(r"Could not find '([^']+)'", str(exc))
        group, _, name = (found.group(1) if found else "config/?").rpartition("/")
        options = [o for o in (exc.options or []) if not o.startswith("base_")]
        return ConfigError(group or "config", name, options or "an existing config", hint=f"the options in conf/{group}/")
    cause = next((e for e in _chain(exc) if isinstance(e, (ConfigAttributeError, ConfigKeyError, ValidationError))), None)
    key = getattr(cause, "full_key", None)
    if not key:
        return None
    parent = getattr(cause, "object_type", None)
    source = re.search(r"In '([^']+)'", str(exc))  # a key a config file sets, not the command line
    value = _override_value(exc, key) or (f"set in conf/{source.group(1)}.yaml" if source else None)
    if isinstance(cause, ValidationError):
        return ConfigError(key, value, str(cause).splitlines()[0])
    valid = [f.name for f in dataclasses.fields(parent)] if dataclasses.is_dataclass(parent) else "the keys of tamp_ocp/schema.py"
    section = key.rpartition(".")[0] or "the config"
    where = f" ({parent.__name__})" if dataclasses.is_dataclass(parent) else ""
    return ConfigError(key, value, valid, hint=f"{key} is not a key of {section}{where}")


def _chain(exc: BaseException):
    """``exc`` and the exceptions it was raised from."""
    while exc is not None:
        yield exc
        exc = exc.__cause__ or exc.__context__


def _override_value(exc: BaseException, key: str):
    """The value a command-line override gave ``key`` (as Hydra's message quotes it), or None."""
    found = re.search(rf"{re.escape(key)}=(\S+)", str(exc))
    return found.group(1).rstrip("'.") if found else None


# -- builders ------------------------------------------------------------------------------------------------------
def build_domain(cfg: Config):
    """The domain of ``cfg.domain`` (its fields are the domain's options)."""
    return make_domain(**dataclasses.asdict(cfg.domain))


def build_expert(cfg: Config):
    """(domain, expert): the domain, the task planner of ``cfg.planner`` and the TAMP expert refining with
    ``cfg.ocp``'s solver."""
    domain = build_domain(cfg)
    planner = make_planner(cfg.planner.name, **cfg.planner.options)
    options = solver_options(domain, cfg.ocp.solver, cfg.ocp.options)
    return domain, TampExpert(domain, planner, solver=cfg.ocp.solver, solver_options=options, max_replans=cfg.tamp.max_replans)


def build_runtime(cfg: Config, domain, expert, out_dir):
    """The training runtime of ``cfg.runtime``: :class:`InlineRuntime` or :class:`RayRuntime`. The checks that need
    the domain run first, before Ray starts (the shove check needs the domain's ``pushed_distance``)."""
    checked_shove_tolerance(domain, cfg.train.extensions.shove_tolerance)
    check_run_dir(out_dir)  # unwritable or full: a named error before anything trains
    labelled_problems(domain, cfg.part2)  # part2=offline: a missing or foreign labels file, named before Ray starts
    if cfg.policy.name == "ppo":
        from tamp_ocp.runtime.ppo import PPORuntime

        return PPORuntime(domain, out_dir, cfg)
    if cfg.runtime.name == "ray":
        import functools

        from tamp_ocp.runtime.ray_runtime import RayRuntime

        return RayRuntime(functools.partial(build_expert, cfg), domain, out_dir, cfg)
    from tamp_ocp.runtime import InlineRuntime

    torch.set_num_threads(cfg.runtime.torch_threads)
    return InlineRuntime(domain, expert, out_dir, cfg)

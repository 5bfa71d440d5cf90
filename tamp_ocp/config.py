"""Turn a Hydra/OmegaConf config into tamp_ocp objects, checking every choice against its registry."""

from __future__ import annotations

from typing import Any

from tamp_ocp.domains import make_domain
from tamp_ocp.errors import ConfigError
from tamp_ocp.ocp import SOLVERS, IpoptOptions, SqpOptions
from tamp_ocp.task import make_planner
from tamp_ocp.tamp import TampExpert

MODES = ("plan",)


def _plain(cfg) -> dict:
    try:
        from omegaconf import OmegaConf

        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    except Exception:
        return dict(cfg)


def _options(cls, values: dict, key: str):
    known = set(cls.__dataclass_fields__)
    unknown = set(values) - known
    if unknown:
        raise ConfigError(f"{key}.{sorted(unknown)[0]}", values[sorted(unknown)[0]], known)
    return cls(**values)


def build_expert(cfg: Any):
    """(domain, expert) from a config with ``domain``, ``planner``, ``ocp`` and ``tamp`` sections."""
    cfg = _plain(cfg)
    d = dict(cfg["domain"])
    domain_name = d.pop("name")
    domain = make_domain(domain_name, **d)
    p = dict(cfg["planner"])
    planner = make_planner(p.pop("name"), **p)
    o = dict(cfg["ocp"])
    solver = o.pop("solver")
    if solver not in SOLVERS:
        raise ConfigError("ocp.solver", solver, SOLVERS)
    options = _options(SqpOptions if solver == "sqp" else IpoptOptions, o.get("options", {}) or {}, "ocp.options")
    tamp = cfg.get("tamp", {}) or {}
    expert = TampExpert(domain, planner, solver=solver, solver_options=options, max_replans=int(tamp.get("max_replans", 5)))
    return domain, expert


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ConfigError("mode", mode, MODES)
    return mode

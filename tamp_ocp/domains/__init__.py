"""Domain registry: ``make_domain(name, **config)``. Each domain package gives its symbolic domain, problem
sampler, simulator, observation builder, the OCP of each action, and its success test."""

from __future__ import annotations

from tamp_ocp.errors import ConfigError

DOMAINS = ("pick2d", "robosuite")


def make_domain(name: str, **config):
    if name == "pick2d":
        from tamp_ocp.domains.pick2d import Pick2DDomain

        return Pick2DDomain(**config)
    if name == "robosuite":
        from tamp_ocp.domains.robosuite import RobosuiteDomain

        return RobosuiteDomain(**config)
    raise ConfigError("domain", name, DOMAINS)

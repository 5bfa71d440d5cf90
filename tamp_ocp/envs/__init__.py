"""TorchRL EnvBase wrappers over the domains' simulators."""

from tamp_ocp.envs.domain_env import DomainEnv

__all__ = ["DomainEnv"]

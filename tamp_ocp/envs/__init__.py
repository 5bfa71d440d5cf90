"""TorchRL EnvBase wrappers over the domains' simulators."""

from tamp_ocp.envs.pick2d import Pick2DEnv

__all__ = ["Pick2DEnv"]

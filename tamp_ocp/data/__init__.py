"""Datasets D_task, D_motion, D_neg (TorchRL replay buffers, per-source mix, saved atomically)."""

from tamp_ocp.data.datasets import Dataset

__all__ = ["Dataset"]

"""Datasets D_task, D_motion, D_neg (TorchRL replay buffers, per-source mix, saved atomically)."""

from tamp_ocp.data.datasets import CAPACITY, Dataset

__all__ = ["CAPACITY", "Dataset"]

"""What both domains' observation builders share: a flat vector of named slices, and a scale per entry from
a scale per slice (``PolicySpec.obs_scale``)."""

from __future__ import annotations

from typing import Iterable

import numpy as np


def named_slices(sizes: Iterable[tuple[str, int]]) -> dict[str, slice]:
    """Consecutive slices of a flat vector, one per (name, size), in order."""
    out, start = {}, 0
    for name, size in sizes:
        out[name] = slice(start, start + size)
        start += size
    return out


def entry_scales(slices: dict[str, slice], slice_scales: dict[str, float]) -> np.ndarray:
    """(size,) the scale of every entry: its slice's scale."""
    out = np.ones(max(s.stop for s in slices.values()))
    for name, s in slices.items():
        out[s] = slice_scales[name]
    return out

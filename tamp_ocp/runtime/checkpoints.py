"""Checkpoints and policy files read without running code.

A ``.pt`` file is a pickle: loaded with ``torch.load(weights_only=False)`` it may call any function it names (a file
whose pickle names ``os.system`` runs a command before any error). :func:`load_checkpoint` reads with
``weights_only=True``: tensors, plain containers and the types named in :data:`SAFE_GLOBALS` only (numpy arrays and
scalars, and the plain dataclasses a run's Q_task holds). The file's globals are listed before anything is unpickled
(``torch.serialization.get_unsafe_globals_in_checkpoint``), so one outside the list is refused by name and nothing of
the file is executed; the listed ones are imported by name only then (a pick2d checkpoint does not import robosuite).

    state = load_checkpoint("out/run/checkpoint.pt")   # dict; CheckpointError names what is wrong and what to do
"""

from __future__ import annotations

import importlib
import pickle
import time
import zipfile
from pathlib import Path

import numpy as np
import torch

from tamp_ocp.errors import CheckpointError

# qualified names a checkpoint may hold beyond torch's own defaults: numpy's array and scalar reconstruction (no
# callable but the array constructors), and the dataclasses of Q_task's items (fields only, no code on load)
SAFE_GLOBALS = frozenset({
    "builtins.frozenset", "builtins.set",
    "numpy.ndarray", "numpy.dtype", "numpy._core.multiarray._reconstruct", "numpy._core.multiarray.scalar",
    "numpy.core.multiarray._reconstruct", "numpy.core.multiarray.scalar",
    "tamp_ocp.workers.planning.ProblemItem", "tamp_ocp.task.symbolic.Atom",
    "tamp_ocp.domains.pick2d.sampler.Pick2DProblem", "tamp_ocp.domains.robosuite.sampler.RobosuiteProblem",
})
SAFE_PREFIXES = ("numpy.dtypes.",)  # numpy's dtype classes (Float64DType, …): types, not callables with effects
# built when an array's dtype is unpickled, though the archive's global listing does not name them
DTYPE_CLASSES = [getattr(np.dtypes, n) for n in dir(np.dtypes) if n.endswith("DType") and isinstance(getattr(np.dtypes, n), type)]

WRITTEN_BY = "a checkpoint.pt that run.py mode=train wrote, a snapshot of one, or a models/*.pt file"


def _resolve(name: str):
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def load_checkpoint(path: str | Path) -> dict:
    """The dict saved at ``path`` by a run (``checkpoint.pt``, ``snapshots/*.pt``) or
    :func:`~tamp_ocp.runtime.inline.write_policy_file`, read with ``weights_only=True``. Raises
    :class:`~tamp_ocp.errors.CheckpointError` for a missing, truncated or foreign file, one that is not a dict, and
    one naming a global outside :data:`SAFE_GLOBALS` (refused before it is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist or is not a file", hint=f"pass {WRITTEN_BY}")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path} is not a torch checkpoint (not a torch.save zip archive: truncated, or another kind of file)",
                              hint=f"pass {WRITTEN_BY}; a run killed while writing keeps its previous checkpoint.pt")
    try:
        names = torch.serialization.get_unsafe_globals_in_checkpoint(path)
    except Exception as e:  # a damaged archive fails here in many ways
        raise CheckpointError(f"{path} cannot be read as a torch checkpoint: {type(e).__name__}: {e}", hint=f"pass {WRITTEN_BY}") from None
    refused = sorted(n for n in names if n not in SAFE_GLOBALS and not n.startswith(SAFE_PREFIXES))
    if refused:
        raise CheckpointError(f"{path} refused: its pickle names {', '.join(refused)}, which loading would call or build; "
                              "tamp_ocp's files hold tensors, plain containers and numpy arrays only",
                              hint=f"load only {WRITTEN_BY}, from a source you trust")
    try:
        with torch.serialization.safe_globals([_resolve(n) for n in names] + DTYPE_CLASSES):
            state = torch.load(path, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, AttributeError, ImportError) as e:
        raise CheckpointError(f"{path} cannot be read as a torch checkpoint: {type(e).__name__}: {str(e).splitlines()[0]}",
                              hint=f"pass {WRITTEN_BY}") from None
    if not isinstance(state, dict) or "spec" not in state or "trainers" not in state:
        raise CheckpointError(f"{path} holds a {type(state).__name__} without a policy spec and trainers, not a tamp_ocp checkpoint",
                              hint=f"pass {WRITTEN_BY}")
    return state


class PeriodicSaves:
    """When a training loop saves: :meth:`after_step` (after each iteration or round) writes ``runtime.snapshot()``
    once ``snapshot_every_s`` has passed since the last one (None or 0: never) and ``runtime.checkpoint()`` once
    ``checkpoint_every_s`` has (0: every time); the clocks start at construction."""

    def __init__(self, checkpoint_every_s: float, snapshot_every_s: float | None):
        self.checkpoint_every_s, self.snapshot_every_s = checkpoint_every_s, snapshot_every_s
        self.last_checkpoint = self.last_snapshot = time.perf_counter()

    def after_step(self, runtime) -> None:
        if self.snapshot_every_s and time.perf_counter() - self.last_snapshot >= self.snapshot_every_s:
            runtime.snapshot()
            self.last_snapshot = time.perf_counter()
        if time.perf_counter() - self.last_checkpoint >= self.checkpoint_every_s:
            runtime.checkpoint()
            self.last_checkpoint = time.perf_counter()

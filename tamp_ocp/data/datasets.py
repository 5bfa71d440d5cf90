"""The datasets D_task, D_motion and D_neg: TorchRL replay buffers, one per source, saved to disk so a run
survives a restart.

Each row is a TensorDict. Rows carry a ``source`` (e.g. ``optimal`` — from the planner, ``rollout`` — from
structured rollouts, ``negative``); :meth:`Dataset.sample` draws from the sources in the configured mix
(the authors' per-source sampling), renormalised over the sources that have rows.

:meth:`Dataset.save` writes ``<dir>/<name>/<source>/`` with ``ReplayBuffer.dumps`` into a temporary folder, with a
``manifest.json`` of every file's SHA-256, and swaps it in, so a kill during a save leaves the previous copy readable;
:meth:`Dataset.load` checks the files against the manifest (a truncated storage file would otherwise load as rows of
zeros) and refuses a changed or missing one with :class:`~tamp_ocp.errors.DatasetError`, as it refuses a file that
loading would let run code (a pickle naming a global, a foreign class named in a storage's metadata); it restores the rows, also
into a Dataset of another ``capacity`` (rows per source; a full source overwrites its oldest rows): then it keeps the
newest rows that fit.
"""

from __future__ import annotations

import hashlib
import json
import logging
import pickle
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from tamp_ocp.errors import DatasetError
from tamp_ocp.schema import TrainConfig

logging.getLogger("torchrl").setLevel(logging.WARNING)


CAPACITY = TrainConfig.dataset_capacity  # rows per source (train.dataset_capacity)


def _saved_capacity(path: Path) -> int:
    """The capacity of the buffer saved with ``ReplayBuffer.dumps`` at ``path`` (its storage's leading size)."""
    return int(json.loads((path / "storage" / "meta.json").read_text())["shape"][0])


def _saved_rows(path: Path, capacity: int) -> TensorDict:
    """The rows of a buffer saved with ``ReplayBuffer.dumps`` at ``path`` with ``capacity`` rows, oldest first."""
    buffer = ReplayBuffer(storage=LazyTensorStorage(capacity))
    buffer.loads(path)
    rows = buffer[:len(buffer)]
    if len(buffer) < capacity:
        return rows
    cursor = json.loads((path / "writer" / "metadata.json").read_text())["cursor"]  # the next slot to overwrite: the oldest
    return torch.cat([rows[cursor:], rows[:cursor]], 0)


MANIFEST = "manifest.json"


def _digests(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` but the manifest, by path relative to it."""
    out = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST):
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        out[str(path.relative_to(folder))] = h.hexdigest()
    return out


class _PlainUnpickler(pickle.Unpickler):
    """Unpickles plain data only (dicts, lists, tuples, numbers, strings): a pickle naming any global, the class or
    function it would build or call, is refused before anything is built."""

    def find_class(self, module, name):
        raise pickle.UnpicklingError(f"it names {module}.{name}")


PLAIN_TENSORDICT = "<class 'tensordict._td.TensorDict'>"  # the only "_type" a saved storage's meta.json may name


def _json_types(value) -> list:
    """Every "_type" value anywhere in a parsed JSON document."""
    if isinstance(value, dict):
        return [v for k, v in value.items() if k == "_type"] + [t for v in value.values() for t in _json_types(v)]
    if isinstance(value, list):
        return [t for v in value for t in _json_types(v)]
    return []


def _check_runs_no_code(name: str, folder: Path) -> None:
    """Raise DatasetError for a file that ``ReplayBuffer.loads`` would let run code, before it reads any (the manifest
    proves a folder intact, not harmless: whoever wrote it can write its manifest too). TorchRL reads ``prefetch.pkl``
    with ``pickle.load`` and a ``transform.t`` with ``torch.load``; tensordict imports the class a storage's
    ``meta.json`` names as its ``_type``. A run's own saves hold a plain pickled dict, no transform, and plain
    TensorDicts."""
    hint = f"load datasets only from runs you trust; delete {folder} to start {name} empty"
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if path.name == "transform.t":
            raise DatasetError(f"dataset {name} in {folder}: {rel} refused: loading it would unpickle a transform, which tamp_ocp never saves", hint=hint)
        if path.suffix == ".pkl":
            try:
                with open(path, "rb") as f:
                    _PlainUnpickler(f).load()
            except (pickle.UnpicklingError, EOFError, ValueError, TypeError, IndexError) as e:
                raise DatasetError(f"dataset {name} in {folder}: {rel} refused: {e}; only plain data may be unpickled", hint=hint) from None
        if path.suffix == ".json" and path.name != MANIFEST:
            try:
                types = _json_types(json.loads(path.read_text()))
            except (OSError, ValueError) as e:
                raise DatasetError(f"dataset {name} in {folder}: {rel} is unreadable ({e})", hint=hint) from None
            foreign = sorted({str(t) for t in types} - {PLAIN_TENSORDICT})
            if foreign:
                raise DatasetError(f"dataset {name} in {folder}: {rel} refused: it names the type {', '.join(foreign)}, which loading would "
                                   "import and build; tamp_ocp saves plain TensorDicts", hint=hint)


def _check_manifest(name: str, folder: Path) -> None:
    """Raise DatasetError when a file the manifest lists is missing or differs (a folder saved before manifests passes)."""
    manifest = folder / MANIFEST
    if not manifest.exists():
        return
    hint = f"delete {folder} to start {name} empty, or resume from an intact copy of the run"
    try:
        saved = json.loads(manifest.read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(f"dataset {name} in {folder}: its {MANIFEST} is unreadable ({e})", hint=hint) from None
    found = _digests(folder)
    for rel, digest in saved.items():
        if rel not in found:
            raise DatasetError(f"dataset {name} in {folder} is damaged: {rel} is missing", hint=hint)
        if found[rel] != digest:
            raise DatasetError(f"dataset {name} in {folder} is damaged: {rel} differs from what was saved (truncated or changed)", hint=hint)


class Dataset:
    def __init__(self, name: str, capacity: int = CAPACITY, mix: dict[str, float] | None = None, seed: int = 0):
        if int(capacity) < 1:
            raise ValueError(f"dataset {name}: capacity={capacity}; give the rows to keep per source (≥ 1), e.g. {CAPACITY}")
        self.name, self.capacity = name, int(capacity)
        self.mix = dict(mix or {"optimal": 1.0})
        self.buffers: dict[str, ReplayBuffer] = {}
        self._rng = np.random.default_rng(seed)

    def _buffer(self, source: str) -> ReplayBuffer:
        if source not in self.buffers:
            self.buffers[source] = ReplayBuffer(storage=LazyTensorStorage(self.capacity))
        return self.buffers[source]

    def extend(self, rows: TensorDict, source: str = "optimal") -> None:
        if rows.batch_size[0] > 0:
            self._buffer(source).extend(rows)

    def __len__(self) -> int:
        return sum(len(b) for b in self.buffers.values())

    def sizes(self) -> dict[str, int]:
        return {s: len(b) for s, b in self.buffers.items()}

    def rows(self) -> dict[str, TensorDict]:
        """Every row held, per source."""
        return {s: b[:len(b)] for s, b in self.buffers.items() if len(b)}

    def sample(self, batch_size: int) -> TensorDict:
        """``batch_size`` rows split over the sources by the mix (sources without rows are skipped)."""
        live = [s for s, b in self.buffers.items() if len(b) and self.mix.get(s, 0.0) > 0]
        if not live:
            raise ValueError(f"dataset {self.name} has no rows to sample from sources {sorted(self.mix)}")
        w = np.array([self.mix[s] for s in live], float)
        counts = self._rng.multinomial(batch_size, w / w.sum())
        parts = [self.buffers[s].sample(int(c)) for s, c in zip(live, counts) if c > 0]
        return torch.cat(parts, 0)

    def save(self, directory: str | Path) -> Path:
        target = Path(directory) / self.name
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{self.name}."))
        for source, buf in self.buffers.items():
            if len(buf):
                buf.dumps(tmp / source)
        (tmp / MANIFEST).write_text(json.dumps(_digests(tmp), indent=1))
        old = target.with_name(f".{self.name}.old")
        if old.exists():
            shutil.rmtree(old)
        if target.exists():
            target.rename(old)
        tmp.rename(target)
        if old.exists():
            shutil.rmtree(old)
        return target

    def _saved_path(self, directory: str | Path) -> Path:
        target = Path(directory) / self.name
        if not target.exists() and target.with_name(f".{self.name}.old").exists():
            target = target.with_name(f".{self.name}.old")  # killed between the two renames of save()
        return target

    def is_saved_in(self, directory: str | Path) -> bool:
        return self._saved_path(directory).exists()

    def load(self, directory: str | Path, obs_dim: int | None = None) -> "Dataset":
        """The rows saved under ``directory`` (checked against the manifest); with ``obs_dim``, rows whose
        ``observation`` has another width are refused (a folder from a run of another policy spec)."""
        target = self._saved_path(directory)
        if not target.exists():
            raise FileNotFoundError(f"no saved dataset {self.name} under {directory}")
        _check_manifest(self.name, target)
        _check_runs_no_code(self.name, target)
        for src in sorted(p for p in target.iterdir() if p.is_dir()):
            try:
                saved = _saved_capacity(src)
                if saved == self.capacity:
                    self._buffer(src.name).loads(src)
                else:  # saved with another capacity: its rows oldest first, so that a smaller buffer keeps the newest
                    self.buffers.pop(src.name, None)
                    self._buffer(src.name).extend(_saved_rows(src, saved))
            except (OSError, ValueError, KeyError, RuntimeError) as e:
                raise DatasetError(f"dataset {self.name}: the {src.name} rows in {src} are unreadable ({type(e).__name__}: {e})",
                                   hint=f"delete {target} to start {self.name} empty, or resume from an intact copy of the run") from None
            buf = self.buffers[src.name]
            width = buf[:1]["observation"].shape[-1] if obs_dim is not None and len(buf) and "observation" in buf[:1].keys() else obs_dim
            if width != obs_dim:
                raise DatasetError(f"dataset {self.name} in {target} holds observations of {width} values; this policy spec reads {obs_dim}",
                                   hint="resume it with the domain and spec it was gathered with, or start a new run")
        return self

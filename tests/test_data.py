"""Datasets: per-source mix, and rows survive a save/load (a restart)."""

import pytest
import torch
from tensordict import TensorDict

from tamp_ocp.data import Dataset


def rows(n, value):
    return TensorDict({"observation": torch.full((n, 3), float(value)), "label": torch.full((n,), value)}, batch_size=[n])


def test_sources_are_sampled_by_the_mix():
    d = Dataset("task", mix={"optimal": 3.0, "rollout": 1.0})
    d.extend(rows(50, 0), "optimal")
    d.extend(rows(50, 1), "rollout")
    batch = d.sample(4000)
    assert batch.shape == (4000,)
    assert abs((batch["label"] == 1).float().mean().item() - 0.25) < 0.03
    d.extend(rows(5, 2), "negative")  # not in the mix: never sampled
    assert (d.sample(500)["label"] != 2).all()


def test_save_then_load_keeps_every_row(tmp_path):
    d = Dataset("motion")
    d.extend(rows(7, 3))
    d.save(tmp_path)
    d.extend(rows(2, 4))
    d.save(tmp_path)  # the second save replaces the first
    restored = Dataset("motion").load(tmp_path)
    assert restored.sizes() == {"optimal": 9}
    assert sorted(restored.sample(200)["label"].unique().tolist()) == [3, 4]


def test_a_full_source_overwrites_its_oldest_rows_and_reloads_into_another_capacity_keeping_the_newest(tmp_path):
    """13 rows into a capacity of 10 keep rows 3–12; saved and loaded into capacities 10, 20 and 5 they give rows
    3–12, 3–12 and 8–12, and the next writes overwrite the oldest of those (not whatever the storage's slot order is)."""
    d = Dataset("D_motion", capacity=10)
    d.extend(TensorDict({"x": torch.arange(13.0)}, batch_size=[13]))
    d.save(tmp_path)
    values = lambda ds: sorted(ds.rows()["optimal"]["x"].tolist())  # noqa: E731
    assert values(d) == list(range(3, 13))
    for capacity, kept, after in [(10, range(3, 13), [*range(6, 13), 100, 101, 102]), (20, range(3, 13), [*range(3, 13), 100, 101, 102]),
                                  (5, range(8, 13), [11, 12, 100, 101, 102])]:
        loaded = Dataset("D_motion", capacity=capacity).load(tmp_path)
        assert values(loaded) == list(kept)
        loaded.extend(TensorDict({"x": torch.arange(100.0, 103.0)}, batch_size=[3]))
        assert values(loaded) == after


def test_a_damaged_or_foreign_dataset_folder_is_a_named_error(tmp_path):
    from tamp_ocp.errors import DatasetError

    d = Dataset("D_motion")
    d.extend(TensorDict({"observation": torch.randn(50, 7), "label": torch.zeros(50)}, batch_size=[50]))
    d.save(tmp_path)
    assert len(Dataset("D_motion").load(tmp_path, obs_dim=7)) == 50
    with pytest.raises(DatasetError, match="holds observations of 7 values; this policy spec reads 9"):
        Dataset("D_motion").load(tmp_path, obs_dim=9)
    storage = tmp_path / "D_motion" / "optimal" / "storage" / "observation.memmap"
    with open(storage, "r+b") as f:  # loaded without the manifest, the rows would come back as zeros
        f.truncate(10)
    with pytest.raises(DatasetError, match="optimal/storage/observation.memmap differs from what was saved"):
        Dataset("D_motion").load(tmp_path)
    storage.unlink()
    with pytest.raises(DatasetError, match="observation.memmap is missing"):
        Dataset("D_motion").load(tmp_path)


def test_a_resume_whose_datasets_are_damaged_is_a_named_error_and_changes_nothing(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "run.py", "mode=train", "budget.iterations=1", f"hydra.run.dir={tmp_path}"], cwd=root,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    storage = next((tmp_path / "datasets" / "D_motion").rglob("*.memmap"))
    with open(storage, "r+b") as f:
        f.truncate(10)
    before = {p: p.read_bytes() for p in (tmp_path / "checkpoint.pt", tmp_path / "metrics.csv")}
    r = subprocess.run([sys.executable, "run.py", "mode=train", f"resume={tmp_path}", "budget.iterations=2", f"hydra.run.dir={tmp_path}"],
                       cwd=root, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "error: dataset D_motion" in r.stderr and "is damaged" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert all(p.read_bytes() == data for p, data in before.items())


class _Payload:
    """Unpickled, calls os.system: what a dataset folder someone sends could hold in place of prefetch.pkl."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import os
        return os.system, (f"touch {self.marker}",)


def test_a_dataset_folder_whose_files_would_run_code_is_refused_and_nothing_runs(tmp_path):
    """The manifest rewritten to match, as a sender would: a prefetch.pkl that calls os.system and a storage meta.json
    naming another class are refused by name, before TorchRL reads them; the run's own save loads."""
    import json
    import pickle

    from tamp_ocp.data.datasets import MANIFEST, _digests
    from tamp_ocp.errors import DatasetError

    d = Dataset("D_task")
    d.extend(rows(5, 1))
    d.save(tmp_path / "run")
    folder = tmp_path / "run" / "D_task"
    assert len(Dataset("D_task").load(tmp_path / "run")) == 5
    marker = tmp_path / "ran"
    prefetch = folder / "optimal" / "prefetch.pkl"
    original = prefetch.read_bytes()
    prefetch.write_bytes(pickle.dumps(_Payload(marker)))
    (folder / MANIFEST).write_text(json.dumps(_digests(folder)))
    with pytest.raises(DatasetError, match="prefetch.pkl refused: it names posix.system"):
        Dataset("D_task").load(tmp_path / "run")
    assert not marker.exists()
    prefetch.write_bytes(original)
    meta = folder / "optimal" / "storage" / "meta.json"
    meta.write_text(meta.read_text().replace("tensordict._td.TensorDict", "os.system"))
    (folder / MANIFEST).write_text(json.dumps(_digests(folder)))
    with pytest.raises(DatasetError, match="meta.json refused: it names the type <class 'os.system'>"):
        Dataset("D_task").load(tmp_path / "run")

"""Datasets: per-source mix, and rows survive a save/load (a restart)."""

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

"""Part 2's human labels (report §2.3.3–2.4): the labels file a person writes with the labelling interface
(``python -m viz --label``), and the classifier's dataset D_class built from it.

A labels file is JSON lines, one per recorded state: ``domain``, ``n_objects``, ``seed``, ``rollout``, ``t`` (the
state's policy step), ``marked_t`` (the step the person marked), ``label`` ('during': the marked step; 'after':
an earlier step, the report's name; 'uncertain'), and ``configuration`` and ``goal``. The last two rebuild the
problem exactly (``domain.problem_from_configuration``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from tamp_ocp.errors import ConfigError, TampOcpError
from tamp_ocp.policy import mistake_targets
from tamp_ocp.policy.classifier import SHIFT

PRECEDING = 5  # earlier states recorded per mark, SHIFT policy steps apart
LABEL_KEYS = ("domain", "n_objects", "seed", "rollout", "t", "marked_t", "label", "configuration", "goal")
LABELS = ("during", "after", "uncertain")


class LabelsError(TampOcpError):
    """A labels file that cannot be appended to safely: the message names the file, the line and the fix."""


def mark_rows(t: int) -> list[tuple[int, str]]:
    """The (step, label) pairs a mark at segment start ``t`` records: (t, during), then (t − 6k, after) for
    k = 1 … PRECEDING while t − 6k ≥ 0."""
    return [(t, "during")] + [(t - SHIFT * k, "after") for k in range(1, PRECEDING + 1) if t - SHIFT * k >= 0]


class LabelFile:
    """Append-only JSON lines. Opening checks every line already there. A malformed or truncated line (say, from a
    crash mid-write) raises :class:`LabelsError`, naming its line and leaving the file as it is."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.lines, self.rows = 0, []
        if self.path.exists():
            for n, line in enumerate(self.path.read_text().splitlines(), start=1):
                try:
                    row = json.loads(line)
                    missing = [k for k in LABEL_KEYS if k not in row]
                    if missing or row["label"] not in LABELS:
                        raise ValueError(f"missing {missing}" if missing else f"label {row['label']!r}")
                except (ValueError, TypeError) as e:
                    raise LabelsError(f"{self.path}:{n}: not a label line ({e}); nothing was changed. Remove or repair that line "
                                      f"(a crash can leave the last one cut short), or pass another --labels file") from e
                self.rows.append(row)
                self.lines += 1

    def append(self, rows: list[dict]) -> None:
        """Write ``rows`` as lines and fsync before returning."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as f:
            f.write("".join(json.dumps(r) + "\n" for r in rows))
            f.flush()
            os.fsync(f.fileno())
        self.rows += rows
        self.lines += len(rows)


def label_dataset(domain, sim, rows: list[dict]) -> tuple[torch.Tensor, torch.Tensor]:
    """D_class from label ``rows`` (uncertain ones left out): (observations (N, d) of the rebuilt states, targets (N,)
    of :func:`~tamp_ocp.policy.mistake_targets`)."""
    rows = [r for r in rows if r["label"] != "uncertain"]
    obs = []
    for r in rows:
        domain.reset(sim, domain.problem_from_configuration(np.asarray(r["configuration"], float), np.asarray(r["goal"])))
        obs.append(domain.observe_state(domain.read_state(sim)))  # read_state: what the policy sees (pick2d's LIDAR too)
    t = torch.tensor([r["t"] for r in rows])
    marked = torch.tensor([r["marked_t"] for r in rows])
    return torch.as_tensor(np.array(obs, np.float32)).reshape(len(rows), -1), mistake_targets(t, marked, SHIFT)


def labelled_problems(domain, part2) -> list:
    """The problems ``part2=offline`` plans first: one per recorded state of ``part2.labels`` that is not uncertain,
    in the file's order, each rebuilt exactly (``domain.problem_from_configuration``); [] for ``part2=none``."""
    if part2.name == "none":
        return []
    if not part2.labels or not Path(part2.labels).is_file():
        raise ConfigError("part2.labels", part2.labels, "a labels file (python -m viz --label writes one)", hint="part2=offline needs it")
    rows = [r for r in LabelFile(part2.labels).rows if r["label"] != "uncertain"]
    other = [r for r in rows if r["domain"] != domain.name or int(r["n_objects"]) != domain.n_objects]
    if other:
        raise ConfigError("part2.labels", part2.labels, f"labels of {domain.name} with {domain.n_objects} objects",
                          hint=f"{len(other)} of its lines are from {other[0]['domain']} with {other[0]['n_objects']} objects")
    return [domain.problem_from_configuration(np.asarray(r["configuration"], float), np.asarray(r["goal"])) for r in rows]


class ScriptedLabeller:
    """Plays the person of the labelling interface, for tests and benchmarks: on one rollout it presses the keys a
    careful person would. It shifts → until the segment of ``segment`` steps holds the first mistake, then presses
    space; a rollout with no mistake gets u. A mistake is the domain's own check, :meth:`first_mistake`: the objects'
    travel while held at neither end of a step (``domain.held_objects``: knocked or dragged) summed past
    ``threshold`` (m).

    ``noise``: the chance that each decision is the wrong one (space where → was due, → where space was). ``delay``:
    extra → presses after the mistake came into view before space, a slow person. Seeded by ``seed``."""

    def __init__(self, domain, threshold: float = 0.3, noise: float = 0.0, delay: int = 0, segment: int = 12, seed: int = 0):
        if not hasattr(domain, "held_objects"):
            raise ConfigError("scripted labeller domain", domain.name, "pick2d", hint="robosuite has no held_objects check yet")
        self.domain, self.threshold, self.noise, self.delay, self.segment = domain, threshold, noise, delay, segment
        self.rng = np.random.default_rng(seed)

    def first_mistake(self, configurations: np.ndarray) -> int | None:
        """The step (index into ``configurations`` (T + 1, C)) at which the unheld travel passes ``threshold``."""
        c = np.asarray(configurations, float)
        held = self.domain.held_objects(c)
        travel = (self.domain._object_travel(c) * (~held[:-1] & ~held[1:])).sum(axis=1)
        past = np.flatnonzero(np.cumsum(travel) > self.threshold)
        return int(past[0]) + 1 if len(past) else None

    def keys(self, configurations: np.ndarray) -> list[str]:
        """The keys ('right', 'space', 'u') for one rollout, from the segment at step 0 until one loads the next."""
        m, n = self.first_mistake(configurations), len(configurations)
        if m is None:
            return ["u"]
        keys, start, late = [], 0, self.delay
        while start + self.segment <= n:
            due = "space" if start <= m < start + self.segment and late == 0 else "right"
            if due == "right" and start <= m < start + self.segment:
                late -= 1
            key = ({"space": "right", "right": "space"}[due] if self.rng.random() < self.noise else due)
            keys.append(key)
            if key == "space":
                return keys
            start += SHIFT
        return keys  # shifted off the end: the interface loads the next rollout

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
SEGMENT = 12  # policy steps the interface shows at once
LABEL_KEYS = ("domain", "n_objects", "seed", "rollout", "t", "marked_t", "label", "configuration", "goal")
LABELS = ("during", "after", "uncertain")


class LabelsError(TampOcpError):
    """A labels file that cannot be appended to safely: the message names the file, the line and the fix."""


def mark_rows(t: int) -> list[tuple[int, str]]:
    """The (step, label) pairs a mark at segment start ``t`` records: (t, during), then (t − 6k, after) for
    k = 1 … PRECEDING while t − 6k ≥ 0."""
    return [(t, "during")] + [(t - SHIFT * k, "after") for k in range(1, PRECEDING + 1) if t - SHIFT * k >= 0]


class SegmentCursor:
    """The labelling interface's position in one rollout of ``n`` states (report §2.3.3), shared by the viewer
    (``python -m viz --label``) and :class:`Labelling`. :meth:`press` takes 'right', 'left', 'space' or 'u' and
    returns the (step, label) pairs it records and whether the next rollout is due: → / ← shift the segment of
    ``SEGMENT`` steps by ``SHIFT``, off either end loads the next rollout; space records :func:`mark_rows` of the
    segment's first step, u records it as uncertain; both load the next rollout."""

    def __init__(self, n: int):
        self.n, self.start = int(n), 0

    def press(self, key: str) -> tuple[list[tuple[int, str]], bool]:
        if key in ("right", "left"):
            self.start += SHIFT if key == "right" else -SHIFT
            return [], self.start < 0 or self.start + SEGMENT > self.n
        if key == "space":
            return mark_rows(self.start), True
        if key == "u":
            return [(self.start, "uncertain")], True
        raise ValueError(f"unknown key {key!r}: right, left, space or u")


def label_row(domain, seed, rollout: str, t: int, marked_t: int, label: str, configuration, goal) -> dict:
    """One line of a labels file (:data:`LABEL_KEYS`)."""
    return {"domain": domain.name, "n_objects": domain.n_objects, "seed": seed, "rollout": rollout, "t": int(t), "marked_t": int(marked_t),
            "label": label, "configuration": np.asarray(configuration, float).tolist(), "goal": np.asarray(goal).tolist()}


def write_rollout_file(path, domain, configurations: np.ndarray, goal: np.ndarray, success: bool, seed, actions=None) -> Path:
    """One policy episode as the labelling viewer reads it (``rollout_*.npz``): ``configurations`` (T + 1, C), the
    domain's flat state at every step, ``goal`` (n,), ``success``, ``meta`` (JSON: domain, n_objects, objects, seed)
    and, where given, ``actions`` (T, c), the controls between the states (``python -m tamp_ocp.data.export`` needs
    them); written atomically."""
    from tamp_ocp.io import write_npz

    meta = {"kind": "policy_rollout", "domain": domain.name, "n_objects": domain.n_objects, "objects": list(getattr(domain, "names", [])),
            "seed": seed}
    extra = {} if actions is None else {"actions": np.asarray(actions)}
    return write_npz(path, configurations=np.asarray(configurations), goal=np.asarray(goal), success=np.array(bool(success)),
                     meta=np.array(json.dumps(meta)), **extra)


def read_rollout_file(path) -> tuple[np.ndarray, np.ndarray, bool, dict]:
    """(configurations (T + 1, C), goal (n,), success, meta) of a :func:`write_rollout_file` file; a file that is not
    one raises :class:`LabelsError` naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["configurations"], z["goal"], bool(z["success"]), json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError) as e:
        raise LabelsError(f"{path}: not a saved rollout ({e}); save rollouts with `run.py mode=eval eval.record=K`") from e


class LabelFile:
    """Append-only JSON lines. Opening checks every line already there. A malformed or truncated line (say, from a
    crash mid-write) raises :class:`LabelsError`, naming its line and leaving the file as it is."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.lines, self.rows = 0, []
        if self.path.exists():
            self.rows = [self._parse(n, line, "nothing was changed. Remove or repair that line (a crash can leave the last one cut "
                                              "short), or pass another --labels file")
                         for n, line in enumerate(self.path.read_text().splitlines(), start=1)]
            self.lines = len(self.rows)

    def _parse(self, n: int, line, fix: str) -> dict:
        try:
            row = json.loads(line)
            missing = [k for k in LABEL_KEYS if k not in row]
            if missing or row["label"] not in LABELS:
                raise ValueError(f"missing {missing}" if missing else f"label {row['label']!r}")
        except (ValueError, TypeError) as e:
            raise LabelsError(f"{self.path}:{n}: not a label line ({e}); {fix}") from e
        return row

    def new_rows(self) -> list[dict]:
        """Complete lines another process (the viewer) appended since this object last read the file, checked like
        the opening ones. A line still being written (no newline yet) waits for the next call."""
        if not self.path.exists():
            return []
        with open(self.path, "rb") as f:
            lines = f.read().split(b"\n")[self.lines:-1]  # the last element: the unterminated rest, if any
        fresh = [self._parse(n, line, "the run read every line before it. Repair or remove that line, then resume the run")
                 for n, line in enumerate(lines, start=self.lines + 1)]
        self.rows += fresh
        self.lines += len(fresh)
        return fresh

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
    if not rows:  # only 'uncertain' lines: nothing to learn from yet
        return torch.zeros(0, domain.observation_size), torch.zeros(0)
    obs = []
    for r in rows:
        domain.reset(sim, domain.problem_from_configuration(np.asarray(r["configuration"], float), np.asarray(r["goal"])))
        obs.append(domain.observe_state(domain.read_state(sim)))  # read_state: what the policy sees (pick2d's LIDAR too)
    t = torch.tensor([r["t"] for r in rows])
    marked = torch.tensor([r["marked_t"] for r in rows])
    return torch.as_tensor(np.array(obs, np.float32)).reshape(len(rows), -1), mistake_targets(t, marked, SHIFT)


def labelled_problems(domain, part2) -> list:
    """The problems ``part2=offline`` plans first: one per recorded state of ``part2.labels`` that is not uncertain,
    in the file's order, each rebuilt exactly (``domain.problem_from_configuration``); [] for any other ``part2``
    (the online variants read their labels as the run goes: :class:`~tamp_ocp.workers.part2.MistakeSampling`)."""
    if part2.name != "offline":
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
            raise ConfigError("scripted labeller domain", domain.name, "pick2d or robosuite", hint="the domain needs held_objects and object_travel")
        self.domain, self.threshold, self.noise, self.delay, self.segment = domain, threshold, noise, delay, segment
        self.rng = np.random.default_rng(seed)

    def first_mistake(self, configurations: np.ndarray) -> int | None:
        """The step (index into ``configurations`` (T + 1, C)) at which the unheld travel passes ``threshold``."""
        c = np.asarray(configurations, float)
        held = self.domain.held_objects(c)
        travel = (self.domain.object_travel(c) * (~held[:-1] & ~held[1:])).sum(axis=1)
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


def main(argv=None) -> int:
    """``python -m tamp_ocp.workers.labels ROLLOUTS --out LABELS``: the scripted labeller (:class:`ScriptedLabeller`)
    over a folder of saved rollouts (``run.py mode=eval eval.record=K``), through the labelling interface's own
    segments (:class:`SegmentCursor`), appending to a labels file that ``part2=offline part2.labels=LABELS`` plans
    from: the offline variant of the report's Figure 18 without a person."""
    import argparse

    from tamp_ocp.domains import make_domain

    ap = argparse.ArgumentParser(prog="python -m tamp_ocp.workers.labels", description=main.__doc__.splitlines()[0])
    ap.add_argument("rollouts", help="a folder of rollout_*.npz")
    ap.add_argument("--out", required=True, help="the labels file to append to")
    ap.add_argument("--threshold", type=float, default=0.3, help="m of unheld object travel that makes a mistake")
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--delay", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    files = sorted(Path(args.rollouts).glob("rollout_*.npz"))
    if not files:
        raise SystemExit(f"error: {args.rollouts}: no rollout_*.npz; `python run.py mode=eval checkpoint=RUN eval.record=40 "
                         f"hydra.run.dir=DIR` saves 40 in DIR/rollouts")
    meta = read_rollout_file(files[0])[3]
    domain = make_domain(meta["domain"], n_objects=int(meta["n_objects"]))
    labeller, labels = ScriptedLabeller(domain, args.threshold, args.noise, args.delay, seed=args.seed), LabelFile(args.out)
    marks = 0
    for path in files:
        configurations, goal, _, meta = read_rollout_file(path)
        rows = [label_row(domain, meta.get("seed"), path.name, t, marked, label, configurations[t], goal)
                for t, marked, label in scripted_marks(labeller, configurations)]
        labels.append(rows)
        marks += any(r["label"] != "uncertain" for r in rows)
    print(f"{len(files)} rollouts, {marks} marked; {labels.lines} lines in {labels.path}")
    return 0


def scripted_marks(labeller: "ScriptedLabeller", configurations: np.ndarray) -> list[tuple[int, int, str]]:
    """(step, marked step, label) of what ``labeller`` records on one rollout, its keys pressed through a
    :class:`SegmentCursor` until the interface would load the next rollout."""
    cursor, out = SegmentCursor(len(configurations)), []
    for key in labeller.keys(configurations):
        marked, next_rollout = cursor.press(key)
        out += [(t, cursor.start, label) for t, label in marked]
        if next_rollout:
            break
    return out


if __name__ == "__main__":
    raise SystemExit(main())

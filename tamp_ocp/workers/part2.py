"""Part 2's online workers (report §2.3.2, Algorithms 5 and 8): policy rollouts go to a labeller while the run trains,
the states it marks are planned first, and with ``part2=online_classifier`` a mistake classifier trained on those marks
ranks the states of every new rollout.

- Q_roll (:class:`RolloutQueue`): the structured rollouts' episodes (:class:`PolicyRollout`), the newest
  ``part2.q_roll_capacity`` of them; older ones are dropped and counted.
- The labeller (Algorithm 8). ``part2.labeller=scripted``: :class:`Labelling` plays each episode's segments to a
  :class:`~tamp_ocp.workers.labels.ScriptedLabeller` in the run. ``person``: :class:`LiveRollouts` writes the
  episodes to ``RUN/rollouts/live`` for ``python -m viz --label RUN``. Either way the marks are appended to
  ``RUN/labels.jsonl``, which is Q_label: persistent, and read back by the run line by line.
- :class:`MistakeSampling` (Algorithm 5): each new label line of Q_label goes to D_class and, unless uncertain,
  to Q_prob at :data:`LABELLED_PRIORITY`. With a classifier it trains on D_class and pushes the ``part2.top_n``
  states of each new episode that it scores likeliest to precede a mistake, at :data:`CLASSIFIED_PRIORITY`.
  :class:`~tamp_ocp.workers.ProblemSampler` serves Q_prob before Q_task and P: the human's states first, then the
  classifier's, as the report orders them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from tamp_ocp.policy import MistakeClassifier, classifier_loss
from tamp_ocp.workers.labels import LabelFile, ScriptedLabeller, label_dataset, label_row, scripted_marks, write_rollout_file
from tamp_ocp.workers.planning import ProblemItem
from tamp_ocp.workers.queues import PriorityQueue, QueueFull

LABELLED_PRIORITY = 2.0  # Q_prob: a state a labeller marked
CLASSIFIED_PRIORITY = 1.0  # Q_prob: a state the classifier ranked among an episode's likeliest pre-mistake states
LIVE = "live"  # RUN/rollouts/live: the episodes a person labels while the run trains
LATEST = "latest"  # RUN/rollouts/latest: the newest structured rollout at each checkpoint, for the viewer of a run
LABELS_FILE = "labels.jsonl"  # RUN/labels.jsonl: Q_label
PART2_COUNTS = ("label_lines", "D_class", "labelled_pushes", "classified_pushes", "refused_part2_pushes", "q_roll_dropped")


@dataclass
class PolicyRollout:
    """One episode of the policy, as Q_roll carries it: ``configurations`` (T + 1, C), the domain's flat state at every
    step (each rebuilds its problem: ``domain.problem_from_configuration``), ``observations`` (T + 1, d), ``goal`` (n,),
    ``success``, ``number``, its place among the run's episodes, and ``actions`` (T, c), the controls between the
    states."""

    configurations: np.ndarray
    observations: np.ndarray
    goal: np.ndarray
    success: bool
    number: int
    actions: np.ndarray | None = None

    @property
    def name(self) -> str:
        return f"rollout_{self.number:06d}.npz"


class RolloutQueue:
    """Q_roll: the newest ``capacity`` episodes; :meth:`pop` serves the newest first (a labeller should see the
    current policy), and a push beyond ``capacity`` drops the oldest, counted in ``dropped``."""

    def __init__(self, capacity: int):
        self.items: deque[PolicyRollout] = deque()
        self.capacity, self.dropped, self.pushed = int(capacity), 0, 0

    def push(self, rollout: PolicyRollout) -> None:
        self.items.append(rollout)
        self.pushed += 1
        if len(self.items) > self.capacity:
            self.items.popleft()
            self.dropped += 1

    def pop(self) -> PolicyRollout | None:
        return self.items.pop() if self.items else None

    def __len__(self) -> int:
        return len(self.items)


def episode_rollout(episode, number: int) -> PolicyRollout:
    """A :class:`PolicyRollout` from one episode's TensorDict of a TorchRL rollout (T steps)."""
    configurations = torch.cat([episode["configuration"], episode["next", "configuration"][-1:]]).numpy()
    observations = torch.cat([episode["observation"], episode["next", "observation"][-1:]]).numpy().astype(np.float32)
    return PolicyRollout(configurations, observations, episode["goal"][0].numpy(), bool(episode["next", "terminated"][-1]), number,
                         episode["action"].numpy())


class Labelling:
    """Algorithm 8 with a scripted person: every episode in Q_roll is played, segment by segment, to ``labeller``
    (a :class:`~tamp_ocp.workers.labels.ScriptedLabeller`) through the interface's own segments (:func:`scripted_marks`); the
    lines it records are appended to ``labels`` (Q_label)."""

    def __init__(self, domain, q_roll: RolloutQueue, labels: LabelFile, labeller: ScriptedLabeller):
        self.domain, self.q_roll, self.labels, self.labeller = domain, q_roll, labels, labeller

    def step(self) -> int:
        """Label every episode waiting in Q_roll; returns the number of label lines written."""
        written = 0
        while (rollout := self.q_roll.pop()) is not None:
            rows = [label_row(self.domain, rollout.number, rollout.name, t, marked, label, rollout.configurations[t], rollout.goal)
                    for t, marked, label in scripted_marks(self.labeller, rollout.configurations)]
            if rows:
                self.labels.append(rows)
            written += len(rows)
        return written


class LiveRollouts:
    """Algorithm 8's Q_roll for a person: every episode in Q_roll is written to ``folder`` (``RUN/rollouts/live``)
    as a rollout file the labelling viewer reads (``python -m viz --label RUN``); the newest ``keep`` files stay,
    older ones are removed."""

    def __init__(self, domain, q_roll: RolloutQueue, folder: str | Path, keep: int):
        self.domain, self.q_roll, self.folder, self.keep = domain, q_roll, Path(folder), int(keep)

    def step(self) -> int:
        rollouts = []
        while (rollout := self.q_roll.pop()) is not None:
            rollouts.append(rollout)
        save_rollouts(self.folder, self.domain, rollouts, self.keep)
        return len(rollouts)


def save_rollouts(folder: str | Path, domain, rollouts: list[PolicyRollout], keep: int) -> None:
    """Write ``rollouts`` as rollout files in ``folder`` (:func:`~tamp_ocp.workers.labels.write_rollout_file`, named by
    their numbers), then remove all but the newest ``keep`` files there."""
    folder = Path(folder)
    for r in rollouts:
        write_rollout_file(folder / r.name, domain, r.configurations, r.goal, r.success, r.number, actions=r.actions)
    for old in sorted(folder.glob("rollout_*.npz"))[:-keep]:
        old.unlink(missing_ok=True)


class MistakeSampling:
    """Algorithm 5: Q_label → D_class and Q_prob; with ``classifier``, its training and the ranking of new episodes.

    ``labels``: a :class:`LabelFile` read with :meth:`~LabelFile.new_rows`, ``q_prob``: the queue the
    :class:`~tamp_ocp.workers.ProblemSampler` serves first, ``part2``: the run's
    :class:`~tamp_ocp.schema.Part2Config`."""

    def __init__(self, domain, labels: LabelFile, q_prob: PriorityQueue, part2, obs_scale=None, seed: int = 0):
        self.domain, self.labels, self.q_prob, self.part2 = domain, labels, q_prob, part2
        self.sim = domain.make_sim()
        self.obs, self.targets = torch.zeros(0, 0), torch.zeros(0)
        self.classifier = self.optimizer = None
        self.generator = torch.Generator().manual_seed(seed)
        self._obs_scale = obs_scale
        self.labelled_pushes = self.classified_pushes = self.refused_pushes = 0
        self.classifier_steps, self.last_loss = 0, float("nan")

    # -- Q_label → D_class, Q_prob ----------------------------------------------------------------------
    def _add_rows(self, rows: list[dict], push: bool) -> None:
        if not rows:
            return
        obs, targets = label_dataset(self.domain, self.sim, rows)
        if len(obs):
            self.obs = obs if not len(self.obs) else torch.cat([self.obs, obs])
            self.targets = torch.cat([self.targets, targets])
        if push:
            for r in rows:
                if r["label"] != "uncertain":
                    problem = self.domain.problem_from_configuration(np.asarray(r["configuration"], float), np.asarray(r["goal"]))
                    self._push(ProblemItem(problem, origin="labelled", priority=LABELLED_PRIORITY), "labelled_pushes")

    def _push(self, item: ProblemItem, counter: str) -> None:
        try:
            self.q_prob.push(item, item.priority)
            setattr(self, counter, getattr(self, counter) + 1)
        except QueueFull:
            self.refused_pushes += 1  # counted in the metrics, never silent

    # -- the classifier ---------------------------------------------------------------------------------
    def _make_classifier(self) -> None:
        self.classifier = MistakeClassifier(self.obs.shape[1], self._obs_scale)
        self.optimizer = torch.optim.Adam(self.classifier.parameters(), lr=self.part2.classifier_lr)

    def _train(self) -> None:
        if self.classifier is None:
            self._make_classifier()
        for _ in range(self.part2.classifier_steps):
            idx = torch.randint(len(self.obs), (min(128, len(self.obs)),), generator=self.generator)
            loss = classifier_loss(self.classifier, self.obs[idx], self.targets[idx])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            self.classifier_steps += 1
            self.last_loss = float(loss.detach())

    def rank(self, rollout: PolicyRollout) -> list[int]:
        """The steps of ``rollout`` whose states the classifier scores likeliest to precede a mistake, likeliest
        first: ``part2.top_n`` of them (none before the classifier has trained)."""
        if self.classifier is None or self.part2.top_n == 0:
            return []
        with torch.no_grad():
            p = self.classifier.probability(torch.as_tensor(rollout.observations))
        return torch.argsort(p, descending=True)[:self.part2.top_n].tolist()

    # -- one round ----------------------------------------------------------------------------------------
    def step(self, rollouts: list[PolicyRollout] = ()) -> None:
        """Read the new label lines, then (``online_classifier``) train and rank ``rollouts``, the episodes since the
        last call."""
        self._add_rows(self.labels.new_rows(), push=True)
        if not self.part2.classifier:
            return
        if len(self.obs) >= self.part2.classifier_min_rows:
            self._train()
        for rollout in rollouts:
            for t in self.rank(rollout):
                problem = self.domain.problem_from_configuration(rollout.configurations[t], rollout.goal)
                self._push(ProblemItem(problem, origin="classified", priority=CLASSIFIED_PRIORITY), "classified_pushes")

    # -- metrics and checkpoints -------------------------------------------------------------------------
    def counts(self) -> dict:
        return {"label_lines": self.labels.lines, "D_class": len(self.obs), "labelled_pushes": self.labelled_pushes,
                "classified_pushes": self.classified_pushes, "refused_part2_pushes": self.refused_pushes}

    def state(self) -> dict:
        return {"label_lines": self.labels.lines, "counts": self.counts(), "classifier_steps": self.classifier_steps,
                "classifier": None if self.classifier is None else self.classifier.state_dict(),
                "optimizer": None if self.optimizer is None else self.optimizer.state_dict(), "q_prob": self.q_prob.entries()}

    def load_state(self, state: dict) -> None:
        """Continue from :meth:`state`: D_class is rebuilt from the label lines read before (the file keeps them), and
        the lines after them are new to the resumed run."""
        read = int(state["label_lines"])
        rows = self.labels.rows[:read]
        self.labels.rows, self.labels.lines = rows, read
        self._add_rows(rows, push=False)
        for key in ("labelled_pushes", "classified_pushes"):
            setattr(self, key, state["counts"].get(key, 0))
        self.refused_pushes = state["counts"].get("refused_part2_pushes", 0)
        self.classifier_steps = state.get("classifier_steps", 0)
        if state.get("classifier") is not None:
            self._make_classifier()
            self.classifier.load_state_dict(state["classifier"])
            self.optimizer.load_state_dict(state["optimizer"])
        self.q_prob.restore(state["q_prob"])


class Part2Online:
    """The online part of one run (``part2=online`` or ``online_classifier``), the same in both runtimes: Q_roll
    (fed by the structured rollouts), its labeller (:class:`Labelling` or :class:`LiveRollouts`, by
    ``part2.labeller``) and :class:`MistakeSampling` into ``q_prob``. The runtime calls :meth:`step` once per
    iteration (inline) or round (Ray)."""

    def __init__(self, domain, cfg, obs_scale, out_dir, q_prob: PriorityQueue, seed: int = 0):
        part2, self.out_dir = cfg.part2, Path(out_dir)
        self.domain, self.part2, self.seed, self._obs_scale, self.q_prob = domain, part2, seed, obs_scale, q_prob
        self.q_roll = RolloutQueue(part2.q_roll_capacity)
        if part2.labeller == "scripted":
            self.labelling = Labelling(domain, self.q_roll, LabelFile(self.labels_path), make_scripted_labeller(domain, part2, seed))
        else:
            self.labelling = LiveRollouts(domain, self.q_roll, self.out_dir / "rollouts" / LIVE, part2.q_roll_capacity)
        self.sampling = MistakeSampling(domain, LabelFile(self.labels_path), q_prob, part2, obs_scale, seed)
        self._seen = 0

    @property
    def labels_path(self) -> Path:
        return self.out_dir / LABELS_FILE

    def step(self) -> None:
        fresh = [r for r in self.q_roll.items if r.number >= self._seen]  # for the classifier: every new episode, labelled or not
        self._seen = self.q_roll.pushed
        self.labelling.step()
        self.sampling.step(fresh)

    def counts(self) -> dict:
        return {**self.sampling.counts(), "q_roll_dropped": self.q_roll.dropped}

    def state(self) -> dict:
        return {**self.sampling.state(), "q_roll_pushed": self.q_roll.pushed, "q_roll_dropped": self.q_roll.dropped}

    def load_state(self, state: dict, run_dir: str | Path) -> None:
        """Continue the run saved in ``run_dir``: its labels file is copied here if this run writes elsewhere."""
        saved = Path(run_dir) / LABELS_FILE
        if saved.resolve() != self.labels_path.resolve() and saved.exists() and not self.labels_path.exists():
            self.labels_path.parent.mkdir(parents=True, exist_ok=True)
            self.labels_path.write_bytes(saved.read_bytes())
        self.sampling = MistakeSampling(self.domain, LabelFile(self.labels_path), self.q_prob, self.part2, self._obs_scale, self.seed)
        self.sampling.load_state(state)
        if isinstance(self.labelling, Labelling):
            self.labelling.labels = LabelFile(self.labels_path)
        self.q_roll.pushed = self._seen = int(state.get("q_roll_pushed", 0))
        self.q_roll.dropped = int(state.get("q_roll_dropped", 0))


def make_part2(domain, cfg, obs_scale, out_dir, q_prob: PriorityQueue | None, seed: int = 0) -> Part2Online | None:
    """:class:`Part2Online` under ``part2=online`` or ``online_classifier``, else None."""
    return Part2Online(domain, cfg, obs_scale, out_dir, q_prob, seed) if cfg.part2.online else None


def make_scripted_labeller(domain, part2, seed: int = 0) -> ScriptedLabeller:
    return ScriptedLabeller(domain, threshold=part2.scripted_threshold, noise=part2.scripted_noise, delay=part2.scripted_delay, seed=seed)

"""Algorithm 4, the structured-rollout worker: π_task and π_motion run in the TorchRL env (through a
``Collector``) while the action schemas' structure is enforced on the task policy's proposals.

At every step the task policy proposes â (sampled at temperature λ). With a the current action:

- â ≠ a and a.post holds → a finished: remember x as x_prev, push x to Q_task; while â.pre does not hold,
  â is a negative (D_neg), λ ← η·λ and â is resampled (at most ``max_resample`` times); then a ← â;
- â ≠ a and a.post does not hold → â is rejected: a negative, and x_prev goes to Q_task;
- â = a and a.post holds → a is redundant: a negative, and x goes to Q_task.

Then u = π_motion(x | a). An episode that reaches the goal labels D_task (source ``rollout``), each step with the
action followed, except redundant steps: those get the action followed next, as the planner's rows label the steps
at which an action's post-conditions already held (:func:`~tamp_ocp.workers.planning.task_rows`); labelled with
the finished action, they contradicted their own negatives. One that does not reach the goal pushes x_prev, the
state of its last action transition (the report's §1.3: π_motion failed to execute, so query from the last step
where both policies were trusted; its Algorithm 4 listing pushes the final x instead, which hands the planner the
policy's wreckage, e.g. an object shoved beside a finger). With ``recovery_pushes`` = k it also pushes k states
evenly spaced inside that failed last action, after x_prev: states π_motion led itself into before the wreckage,
from which the planner's solutions teach it to recover (DAgger-like; not in the report, 0 turns it off).
With a ``labeller`` (``train.extensions.planner_labels``; not in the report) every episode, reaching the goal or not, labels
D_task at all its steps with the task planner's choices (:mod:`tamp_ocp.workers.planner_labels`), instead of the
relabelled actions followed above. With ``shove_tolerance`` (``train.extensions.shove_tolerance``; not in the report) every action
also has the mid-condition that the objects it does not hold stay where they are: once the objects' travel with the
fingers open (the domain's ``pushed_distance``) exceeds the tolerance inside one action, the state
``SHOVE_LEAD_STEPS`` steps before (at most back to the action's start) goes to Q_task, once per action: the state
π_motion drove itself into on its way to the shove, from which the planner's solution shows how to go around
(DAgger-like; no negative: the task choice was not wrong). The objects' displacement is not a symbolic atom, so
this check reads the env's ``configuration`` key.
With ``free_rollouts`` = p (``train.extensions.free_rollouts``; not in the report; needs a ``labeller``) a fraction p of the
episodes runs the task policy as evaluation does: its argmax at every step, none of the rules above (no negatives,
no pushes, no shove check), so a policy that switches objects every step does so here too; their steps go to D_task
with the planner's labels only (DAgger on the states the policy alone visits: the structured episodes never leave an
unfinished action, so they never visit those). They are counted apart (``free_rollouts``,
``free_rollout_successes``: a running estimate of the policy-alone success rate).
Pre/post-conditions are read from the env's ``symbolic`` key. This structure is enforced in training only, never
in evaluation. The same mistake on consecutive steps is pushed once, and at most ``max_pushes`` states per episode
go to Q_task besides the failed episode's x_prev and recovery states, the shoves' first and at a higher priority
(a full Q_task refuses; refusals are counted).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDict
from torch import nn

from tamp_ocp.errors import ConfigError
from tamp_ocp.policy import PolicySpec, choose, culprit_heads
from tamp_ocp.task import ground_literals
from tamp_ocp.workers.part2 import episode_rollout
from tamp_ocp.workers.planner_labels import LABEL_COUNTS, label_counts
from tamp_ocp.workers.planning import ProblemItem
from tamp_ocp.workers.queues import QueueFull

MAX_RESAMPLE = 5  # resamples of a proposal whose pre-conditions do not hold
MAX_PUSHES = 4  # states an episode pushes to Q_task besides a failure's x_prev and recovery states
SHOVE_LEAD_STEPS = 5  # a shove's push goes this many steps back (0.5 s of control): before the fingers met the object
# Q_task priorities of the rollouts' pushes: below a failed refinement's replan (1.0, planning.py), a shove
# above the others: the planners answer fewer states than the rollouts push, and both are π_motion's own mistakes
ROLLOUT_PRIORITY, SHOVE_PRIORITY = 0.5, 0.75


@dataclass
class Decision:
    """What one step of Algorithm 4 decided: the action to follow, negatives to store, states to push."""

    action: tuple
    negatives: list = field(default_factory=list)
    push: list = field(default_factory=list)  # "x" (current state) or "x_prev"
    redundant: bool = False  # the action kept had already finished (its post-conditions held)


def structured_step(current: tuple, propose, post_holds, pre_holds, max_resample: int = 5) -> Decision:
    """One step of the rules above. ``propose(k)`` samples â at temperature λ·η^k (k resamples so far);
    ``post_holds(a)`` / ``pre_holds(a)`` test the schemas on the current state. Actions are tuples."""
    proposed = propose(0)
    if proposed != current and post_holds(current):
        d = Decision(current, push=["x"])
        k = 0
        while not pre_holds(proposed) and k < max_resample:
            d.negatives.append(proposed)
            k += 1
            proposed = propose(k)
        d.action = proposed
        return d
    if proposed != current:
        return Decision(current, negatives=[proposed], push=["x_prev"])
    if post_holds(current):
        return Decision(current, negatives=[current], push=["x"], redundant=True)
    return Decision(current)


def relabel_redundant(labels: list, redundant: list) -> list:
    """Labels of an episode's steps (one action tuple per step) with every redundant step's label replaced by the
    action the episode followed next (unchanged where it followed none)."""
    out, following = list(labels), None
    for t in range(len(labels) - 1, -1, -1):
        if t + 1 < len(labels) and labels[t + 1] != labels[t]:
            following = labels[t + 1]
        if redundant[t] and following is not None:
            out[t] = following
    return out


def recovery_indices(start: int, end: int, k: int) -> list[int]:
    """k step indices evenly spaced strictly inside the failed action that began at ``start`` (x_prev) and ran to
    the episode's last step ``end − 1`` (fewer when the action is too short)."""
    if k <= 0 or end - 1 - start < 2:
        return []
    inside = np.linspace(start, end - 1, k + 2)[1:-1].round().astype(int)
    return sorted({int(t) for t in inside if start < t < end - 1})


class StructuredPolicy(nn.Module):
    """The rollout policy of Algorithm 4 as a callable on TensorDicts (so a TorchRL Collector can run it).
    Decisions, negatives and pushes of the current batch are kept in ``self.log`` for the worker to drain."""

    def __init__(self, domain, atoms, task_net, motion_policy, cfg, seed: int = 0):
        """``cfg``: the run's :class:`~tamp_ocp.schema.Config` (λ and η from ``cfg.rollouts``, the shove check's
        tolerance from ``cfg.train.extensions``)."""
        super().__init__()
        self.shove_tolerance = checked_shove_tolerance(domain, cfg.train.extensions.shove_tolerance)
        self._recent, self._travel, self._shoved = deque(maxlen=SHOVE_LEAD_STEPS + 1), 0.0, False
        self.domain, self.task_net, self.motion_policy = domain, task_net, motion_policy
        self.temperature, self.eta, self.max_resample = cfg.rollouts.temperature, cfg.rollouts.eta, MAX_RESAMPLE
        self.atoms = list(atoms)
        self.index = {a: i for i, a in enumerate(self.atoms)}
        self.task_spec = PolicySpec(**domain.policy_spec())  # not ``spec``: a TorchRL collector reads that as the policy's output spec
        self.heads = list(self.task_spec.heads)
        self.generator = torch.Generator().manual_seed(seed)
        self.current, self.x_prev, self.x_prev_index, self._last_push = None, None, 0, None
        self.free = False  # run as evaluation does (StructuredRollout's free_rollouts): argmax, none of Alg. 4's rules
        self.clear_log()

    def clear_log(self) -> None:
        """Empty what the steps since the last call decided (the worker drains it once per batch). ``negatives``
        holds (observation, rejected action, culprit heads) tuples."""
        self.log = {"negatives": [], "push": [], "labels": [], "redundant": [], "x_prev": [], "x_prev_index": []}

    def _holds(self, action: tuple, which: str, symbolic: torch.Tensor) -> bool:
        ga = self.domain.ground_action(dict(zip(self.heads, action)))
        for lit in ground_literals(self.domain.symbolic, ga, which):
            if self.domain.symbolic.predicates[lit.atom.predicate].discovered:
                continue
            if bool(symbolic[self.index[lit.atom]]) != lit.positive:
                return False
        return True

    def _watch_for_shoves(self, conf: torch.Tensor, index: int, new_action: bool) -> None:
        """The shared mid-condition (module docstring): objects not held stay put while an action runs."""
        if new_action:
            self._recent.clear()
            self._travel, self._shoved = 0.0, False
        elif self._recent:
            self._travel += self.domain.pushed_distance(np.stack([self._recent[-1].numpy(), conf.numpy()]))
        self._recent.append(conf.clone())
        if not self._shoved and self._travel > self.shove_tolerance:
            self._shoved = True
            self.log["push"].append((index, self._recent[0].clone(), "shove"))

    def _choose(self, obs: torch.Tensor, temperature: float) -> tuple:
        """The task net's choice (one index per head) at observation ``obs`` (d,): argmax at temperature 0."""
        return tuple(int(c[0]) for c in choose(self.task_spec, self.task_net(obs.unsqueeze(0)), temperature, self.generator).values())

    def _propose(self, obs: torch.Tensor, k: int) -> tuple:
        return self._choose(obs, max(self.temperature * self.eta**k, 1e-3))

    def forward(self, td: TensorDict) -> TensorDict:
        obs, sym, conf = td["observation"], td["symbolic"], td["configuration"]
        index = len(self.log["labels"])  # this step's row in the collector's batch
        with torch.no_grad():
            redundant, previous = False, self.current
            if self.free:
                self.current = self._choose(obs, 0.0)
            elif int(td["step"]) == 0 or self.current is None:
                self.current, self.x_prev, self._last_push = self._propose(obs, 0), conf.clone(), None
                self.x_prev_index = index
            else:
                d = structured_step(self.current, lambda k: self._propose(obs, k), lambda a: self._holds(a, "post", sym),
                                    lambda a: self._holds(a, "pre", sym), self.max_resample)
                for neg in d.negatives:
                    blamed = culprit_heads(self.task_spec, dict(zip(self.heads, self.current)), dict(zip(self.heads, neg)))
                    self.log["negatives"].append((obs.clone(), neg, blamed))
                for which in d.push:
                    key = (which, self.current, d.action)
                    if key != self._last_push:  # the same mistake on consecutive steps is one problem, not many
                        self.log["push"].append((index, conf.clone() if which == "x" else self.x_prev.clone(), None))
                    self._last_push = key
                if not d.push:
                    self._last_push = None
                if "x" in d.push and d.action != self.current:
                    self.x_prev, self.x_prev_index = conf.clone(), index
                self.current, redundant = d.action, d.redundant
            new_action = int(td["step"]) == 0 or self.current != previous
            if self.shove_tolerance is not None and not self.free:
                self._watch_for_shoves(conf, index, new_action)
            labels = {h: torch.tensor([v]) for h, v in zip(self.heads, self.current)}
            td["action"] = self.motion_policy(obs.unsqueeze(0), labels)[0].to(torch.float32)
        self.log["labels"].append(self.current)
        self.log["redundant"].append(redundant)
        self.log["x_prev"].append(self.x_prev.clone())
        self.log["x_prev_index"].append(self.x_prev_index)
        return td


# metrics column → StructuredRollout's counter; with a labeller its LABEL_COUNTS too (StructuredRollout.counts)
ROLLOUT_COUNTS = {"rollouts": "episodes", "rollout_successes": "successes", "refused_pushes": "refused_pushes", "rollout_shoves": "shoves",
                  "refused_steps": "refused_steps", "unstable_steps": "unstable_steps"}
FREE_COUNTS = {"free_rollouts": "free_episodes", "free_rollout_successes": "free_successes"}  # with free_rollouts > 0 only


def _env_counter(name: str, doc: str) -> property:
    """A StructuredRollout counter kept by its environment (``env.<name>``), readable and settable on the worker."""
    return property(lambda self: getattr(self.env, name), lambda self, n: setattr(self.env, name, n), doc=doc)


def checked_shove_tolerance(domain, tolerance: float | None) -> float | None:
    """``train.extensions.shove_tolerance`` (m, > 0 by the schema) checked against the domain: the check needs a
    domain that measures shoves (its ``pushed_distance``)."""
    if tolerance is not None and not hasattr(domain, "pushed_distance"):
        raise ConfigError("train.extensions.shove_tolerance", tolerance, f"null for domain {type(domain).__name__}",
                          hint="the check needs the domain's pushed_distance (pick2d has it)")
    return tolerance


def episode_counts(free: bool) -> dict[str, str]:
    """Metrics column → StructuredRollout's own counter, with (``free``) or without free episodes."""
    return {**ROLLOUT_COUNTS, **(FREE_COUNTS if free else {})}


def count_columns(labelled: bool, free: bool = False) -> list[str]:
    """The metrics columns of :meth:`StructuredRollout.counts`, with (``labelled``) or without a labeller, and with
    (``free``) or without free episodes."""
    return [*episode_counts(free), *(LABEL_COUNTS if labelled else ())]


class StructuredRollout:
    """Algorithm 4 as a worker: one episode per :meth:`step`, collected by a TorchRL ``Collector``."""

    def __init__(self, domain, env, task_net, motion_policy, sinks: tuple, cfg, labeller=None, seed: int = 0):
        """``sinks``: (Q_task, D_task, D_neg), what the episodes write to, and under ``part2=online`` a fourth, Q_roll
        (a :class:`~tamp_ocp.workers.part2.RolloutQueue`), which gets every episode; ``cfg``: the run's
        :class:`~tamp_ocp.schema.Config` (``cfg.rollouts``, ``cfg.feedback.random`` and the extensions
        ``recovery_pushes``, ``shove_tolerance`` and ``free_rollouts``). ``labeller``: a
        :class:`~tamp_ocp.workers.planner_labels.PlannerLabeller` (``train.extensions.planner_labels``): every episode,
        goal-reaching or not, labels D_task with the planner's choices at its states instead of the actions followed
        (the redundant-step relabelling then does not apply: the planner's labels cover those steps). Free episodes
        (module docstring) need one."""
        from torchrl.collectors import Collector

        extensions = cfg.train.extensions
        if extensions.free_rollouts > 0 and labeller is None:
            raise ValueError("free rollouts are labelled by the task planner only: give a labeller")
        self.domain, self.env = domain, env
        self.q_task, self.d_task, self.d_neg = sinks[:3]
        self.random_feedback = cfg.feedback.random
        self.rng = np.random.default_rng(seed)
        self.policy = StructuredPolicy(domain, env.atoms, task_net, motion_policy, cfg, seed=seed)
        env.max_steps = cfg.rollouts.max_steps
        self.collector = Collector(env, self.policy, frames_per_batch=env.max_steps, total_frames=-1, reset_at_each_iter=True)
        self._iterator = iter(self.collector)
        self.max_pushes, self.recovery_pushes, self.labeller = MAX_PUSHES, extensions.recovery_pushes, labeller
        self.free_rollouts = extensions.free_rollouts
        self.episodes = self.successes = self.refused_pushes = self.shoves = 0
        self.free_episodes = self.free_successes = 0
        self.last_episode, self.q_roll = None, sinks[3] if len(sinks) > 3 else None

    def _push(self, configuration: torch.Tensor, goal: torch.Tensor, priority: float = ROLLOUT_PRIORITY) -> None:
        problem = self.domain.problem_from_configuration(configuration.numpy(), goal.numpy())
        try:
            self.q_task.push(ProblemItem(problem, origin="rollout", priority=priority), priority)
        except QueueFull:
            self.refused_pushes += 1  # counted and reported in the metrics, never silent

    def step(self) -> bool:
        self.policy.clear_log()
        # drawn only when asked for, so that runs without free episodes keep their random stream
        free = self.policy.free = bool(self.free_rollouts) and bool(self.rng.random() < self.free_rollouts)
        batch = next(self._iterator)
        # the batch may hold the end of one episode and the start of the next: keep the first episode
        done = batch["next", "done"].squeeze(-1)
        end = int(torch.nonzero(done)[0]) + 1 if done.any() else batch.shape[0]
        episode = self.last_episode = batch[:end]  # kept for inspection (tests, the viewer)
        if self.q_roll is not None:
            self.q_roll.push(episode_rollout(episode, self.q_roll.pushed))
        goal = episode["goal"][0]
        success = bool(episode["next", "terminated"][-1])
        labels = self.policy.log["labels"][:end]
        if self.labeller is not None:
            labels = self.labeller.label_episode(labels, episode["symbolic"], episode["goal_atoms"][0], episode["configuration"])
        if free:
            self.free_episodes += 1
            self.free_successes += int(success)
            self._write_labels(episode, labels, end)
            return success
        self.episodes += 1
        if self.labeller is None:
            labels = relabel_redundant(labels, self.policy.log["redundant"][:end])
        # the batch's steps after ``end`` belong to the next episode (cut short by the reset): not this goal's
        pushed = [(conf, kind) for index, conf, kind in self.policy.log["push"] if index < end]
        mids, others = [c for c, kind in pushed if kind], [c for c, kind in pushed if kind is None]
        self.shoves += sum(kind == "shove" for _, kind in pushed)
        mids = mids[:self.max_pushes]  # shoves first: they are π_motion's own mistakes
        room = self.max_pushes - len(mids)
        if len(others) > room:  # keep an even spread over the episode
            others = [others[int(i)] for i in np.linspace(0, len(others) - 1, room)] if room else []
        if self.random_feedback:  # the report's baseline: as many random visited states instead of the structured ones
            for i in self.rng.choice(end, size=min(len(mids) + len(others), end), replace=False):
                self._push(episode["configuration"][int(i)], goal)
        else:
            for conf in mids:
                self._push(conf, goal, SHOVE_PRIORITY)
            for conf in others:
                self._push(conf, goal)
        negs = self.policy.log["negatives"]
        if negs:
            heads = self.policy.heads
            self.d_neg.extend(TensorDict({"observation": torch.stack([o for o, _, _ in negs]),
                                          **{h: torch.tensor([a[i] for _, a, _ in negs]) for i, h in enumerate(heads)},
                                          **{f"{h}_culprit": torch.tensor([c[h] for _, _, c in negs]) for h in heads}},
                                         batch_size=[len(negs)]), "negative")
        if success:
            self.successes += 1
        if success or self.labeller is not None:
            self._write_labels(episode, labels, end)
        if not success:
            self._push(self.policy.log["x_prev"][end - 1], goal)
            for t in recovery_indices(self.policy.log["x_prev_index"][end - 1], end, self.recovery_pushes):
                self._push(episode["configuration"][t], goal)
        return success

    def _write_labels(self, episode: TensorDict, labels: list, end: int) -> None:
        """The episode's first ``end`` observations to D_task (source ``rollout``), labelled ``labels``."""
        self.d_task.extend(TensorDict({"observation": episode["observation"],
                                       **{h: torch.tensor([a[i] for a in labels]) for i, h in enumerate(self.policy.heads)}},
                                      batch_size=[end]), "rollout")

    # the environment's counters, read and restored through the worker (each ended its episode)
    refused_steps = _env_counter("refused_steps", "Non-finite actions of the policy its environment refused.")
    unstable_steps = _env_counter("unstable_steps", "Steps on which its environment's simulator diverged.")

    def counts(self) -> dict[str, int]:
        """The cumulative counters by metrics column (:func:`count_columns`), for the metrics and a checkpoint."""
        counts = {column: getattr(self, attr) for column, attr in episode_counts(self.free_rollouts > 0).items()}
        return counts if self.labeller is None else {**counts, **label_counts(self.labeller)}

    def restore_counts(self, counts: dict[str, int]) -> None:
        """Continue a resumed run's :meth:`counts` (a column missing from them starts from 0)."""
        for column, attr in episode_counts(self.free_rollouts > 0).items():
            setattr(self, attr, counts.get(column, 0))
        for column, attr in (LABEL_COUNTS.items() if self.labeller is not None else ()):
            setattr(self.labeller, attr, counts.get(column, 0))

    def shutdown(self) -> None:
        self.collector.shutdown()

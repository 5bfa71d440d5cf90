"""``runtime=ray``: each worker type as Ray actors (counts from the config), the queues and datasets in their
own actors, policy weights broadcast through the object store. ``ray.address=auto`` joins a running cluster;
the default starts a local one with ``num_cpus``.

The actors run the same worker classes as the inline runtime (task planners, motion planners, structured
rollouts when the feedback includes the task loop, one trainer per network); they see the queue and dataset
actors through small proxies with the same methods (push/pop/len, extend/sample/len). The driver runs rounds
of ``round_s`` seconds: every actor works for the round, then the trainers' weights are put in the object store
once and sent to every motion planner and rollout worker; every ``checkpoint_every_s`` (and at the end) the datasets
and a checkpoint are saved. Rollout workers start once both networks have been trained for a round.

The task planners keep at most ``plans_ahead`` plans per motion planner waiting in Q_motion (``TaskPlanner``): one
left running plans about twice as fast as a motion planner refines (2 objects: 31 plans against 17 refined in 100 s),
Q_motion grows without end, and as it serves the highest priority first the plans of new problems (priority 0)
wait for ever behind those of failed refinements and rollout states: ``p_new`` would not reach the motion planners.

Faults (``runtime.max_restarts``): every actor is restarted by Ray after its process dies, up to ``max_restarts`` times,
and calls to it wait for the new process and are retried (``max_task_retries``), so a planner whose queue actor died
simply waits. What the new process lacks the driver puts back after the round, as it finds a changed process id:
the dataset actor reloads its sets from the run's last checkpoint by itself, Q_task gets the checkpoint's entries,
a trainer the checkpoint's weights and optimiser, a planner or rollout worker its last reported counts (and the
weights, which every round sends anyway). What was lost is counted in ``metrics.csv`` (``FAULT_COLUMNS``): restarts
per kind of actor, dataset rows and training steps since the checkpoint, queued items; a planner or rollout worker
loses the plan or episode it was working on and the counts of that round.
"""

from __future__ import annotations

import io
import os
import time
import uuid
from dataclasses import asdict
from pathlib import Path

import ray
import torch

from tamp_ocp.errors import ConfigError
from tamp_ocp.io import atomic_write_bytes
from tamp_ocp.runtime.checkpoints import PeriodicSaves, load_checkpoint
from tamp_ocp.runtime.inline import CHECKPOINT, LATEST_KEPT, check_resumable, make_datasets, make_labeller, write_snapshot
from tamp_ocp.runtime.metrics import MetricsLog
from tamp_ocp.workers import ORIGIN_COUNTS, count_columns, make_part2
from tamp_ocp.workers.part2 import LATEST, save_rollouts

QUEUE_CAPACITY = 10_000  # items Q_task and Q_motion hold (a full queue refuses; refusals are counted)
DATASETS = ("D_motion", "D_task", "D_neg")
ACTOR_KINDS = ("task_planner", "motion_planner", "rollout", "trainer", "dataset", "queue")
FAULT_COLUMNS = (*(f"restarts_{k}" for k in ACTOR_KINDS), "lost_rows", "lost_train_steps", "lost_queue_items")
OWNER = ".owner"  # in a datasets folder: the run token of the dataset actor that saved it


class _Actor:
    def pid(self) -> int:
        """The process id: a new one means Ray restarted the actor (the driver then puts back its state)."""
        return os.getpid()


class _QueueActor(_Actor):
    def __init__(self, name: str, capacity: int, ties: str = "oldest"):
        from tamp_ocp.workers import PriorityQueue

        self.q = PriorityQueue(name, capacity, ties)

    def push(self, item, priority=0.0):
        self.q.push(item, priority)

    def pop(self):
        return self.q.pop()

    def size(self):
        return len(self.q)

    def entries(self):
        return self.q.entries()

    def restore(self, entries):
        self.q.restore(entries)


class _DatasetActor(_Actor):
    """D_task, D_motion and D_neg. ``save`` marks the folder with the run's ``token``; a restarted actor (the same
    arguments) finds its own run's last save in ``restore_dir`` and reloads it, before it answers any call."""

    def __init__(self, train, seed: int, restore_dir: str | None = None, token: str = ""):
        self.sets = dict(zip(("D_task", "D_motion", "D_neg"), make_datasets(train, seed)))
        self.token = token
        owner = Path(restore_dir) / OWNER if restore_dir else None
        if owner is not None and owner.exists() and owner.read_text() == token:
            self.load(restore_dir)

    def extend(self, name, rows, source="optimal"):
        self.sets[name].extend(rows, source)

    def sample(self, name, n):
        return self.sets[name].sample(n)

    def size(self, name):
        return len(self.sets[name])

    def save(self, directory):
        for d in self.sets.values():
            d.save(directory)
        atomic_write_bytes(Path(directory) / OWNER, self.token.encode())

    def load(self, directory, obs_dim=None):
        for d in self.sets.values():
            if d.is_saved_in(directory):
                d.load(directory, obs_dim=obs_dim)


class RemoteQueue:
    """A queue actor seen through the PriorityQueue interface."""

    def __init__(self, handle):
        self.h = handle

    def push(self, item, priority=0.0):
        ray.get(self.h.push.remote(item, priority))

    def pop(self):
        return ray.get(self.h.pop.remote())

    def __len__(self):
        return ray.get(self.h.size.remote())

    def entries(self):
        return ray.get(self.h.entries.remote())

    def restore(self, entries):
        ray.get(self.h.restore.remote(entries))


class RemoteRollouts:
    """The Q_roll actor seen by one rollout worker as a RolloutQueue (``part2=online``): its episodes are numbered
    from ``base`` (each worker its own range), and the driver drains them every round, oldest first."""

    def __init__(self, handle, base: int):
        self.h, self.base, self.count, self.dropped = handle, int(base), 0, 0

    @property
    def pushed(self) -> int:
        return self.base + self.count

    def push(self, rollout) -> None:
        from tamp_ocp.workers import QueueFull

        try:
            ray.get(self.h.push.remote(rollout, -float(rollout.number)))
        except QueueFull:
            self.dropped += 1  # the driver has not drained Q_roll for a long time
        self.count += 1


ROLLOUT_NUMBERS = 1_000_000  # episode numbers per rollout worker (RemoteRollouts.base)
# Every queue and dataset call is an actor task, and Ray's GCS keeps each task attempt's events (about 3 KB) for its
# state API up to a bound (100k by default): the GCS grew 123 MiB an hour in a 2-hour soak, and 3 KB a call in
# sweeps/gcs_task_events.py, flat with this bound (docs/reliability.md#long-runs). Nothing here reads task events.
GCS_TASK_EVENTS = 1_000
Q_ROLL_REFUSED = "q_roll_refused"  # metrics column: episodes a rollout worker could not push to the full Q_roll actor


class RemoteDataset:
    """A dataset actor's set seen through the Dataset interface. With ``prefetch=k`` a sample of n rows comes from
    one draw of k·n rows fetched at once (one call to the actor for k batches instead of k): a trainer's batches
    then see rows up to k steps late, and the actor, which every trainer and planner calls, is not the bottleneck.

    ``len`` asks the actor at most every ``size_every_s`` seconds: the task trainer asks for D_neg's size at every
    step (about 2 ms a call, a fifth of a step), and as a set never shrinks a size up to that old is a lower bound."""

    def __init__(self, handle, name: str, prefetch: int = 1, size_every_s: float = 1.0):
        self.h, self.name, self.prefetch, self.size_every_s = handle, name, prefetch, size_every_s
        self._drawn, self._next = None, 0
        self._size, self._size_at = 0, -float("inf")

    def extend(self, rows, source="optimal"):
        ray.get(self.h.extend.remote(self.name, rows, source))

    def sample(self, n):
        if self.prefetch <= 1:
            return ray.get(self.h.sample.remote(self.name, n))
        if self._drawn is None or self._next + n > self._drawn.batch_size[0]:
            drawn = ray.get(self.h.sample.remote(self.name, n * self.prefetch))
            self._drawn, self._next = drawn[torch.randperm(drawn.batch_size[0])], 0  # a draw comes ordered by source
        self._next += n
        return self._drawn[self._next - n:self._next]

    def __len__(self):
        if time.perf_counter() - self._size_at >= self.size_every_s:
            self._size, self._size_at = ray.get(self.h.size.remote(self.name)), time.perf_counter()
        return self._size


class _PlannerActor(_Actor):
    """A TaskPlanner or a MotionPlanner (``kind``) inside an actor."""

    def __init__(self, kind: str, make_expert, queues: dict, datasets, seed: int, cfg):
        torch.set_num_threads(1)
        from tamp_ocp.workers import MotionPlanner, ProblemSampler, TaskPlanner, labelled_problems

        domain, expert = make_expert()
        self.domain, self.kind = domain, kind
        q_task, q_motion = RemoteQueue(queues["Q_task"]), RemoteQueue(queues["Q_motion"])
        if kind == "task":
            plans_ahead = cfg.runtime.plans_ahead * cfg.runtime.motion_workers
            q_prob = RemoteQueue(queues["Q_prob"]) if "Q_prob" in queues else None  # part2=online: the labelled states first
            sampler = ProblemSampler(domain, q_task, cfg.train.p_new, seed, labelled=labelled_problems(domain, cfg.part2), q_prob=q_prob)
            self.worker = TaskPlanner(domain, expert.planner, sampler, q_motion, plans_ahead)
        else:
            self.worker = MotionPlanner(domain, expert, q_motion, q_task, RemoteDataset(datasets, "D_motion"), RemoteDataset(datasets, "D_task"), cfg, seed)

    def restore_counts(self, counts: dict) -> None:
        """A resumed run's motion planner continues the saved cumulative counts (MotionStats fields)."""
        for key, value in counts.items():
            setattr(self.worker.stats, key, value)

    def set_motion_weights(self, weights):
        from tamp_ocp.policy import PolicySpec, motion_controls, net_from_weights

        spec = PolicySpec(**self.domain.policy_spec())
        self.worker.motion_policy = motion_controls(spec, net_from_weights(spec, "motion", weights))

    def run_for(self, seconds: float) -> dict:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if not self.worker.step() and (self.kind == "task" or len(self.worker.q_motion) == 0):
                time.sleep(0.05)  # enough plans wait for the motion planners, or none to refine yet
        if self.kind == "motion":
            return asdict(self.worker.stats)
        planner = self.worker.planner
        return {"plans": self.worker.plans, "plan_cache_hits": getattr(planner, "cache_hits", 0), "plan_calls": getattr(planner, "calls", 0)}


class _RolloutActor(_Actor):
    """A StructuredRollout worker (Algorithm 4) inside an actor: its own TorchRL env and copies of both networks,
    pushing to the Q_task actor and writing D_task / D_neg through the dataset actor."""

    def __init__(self, make_expert, spec: dict, queues: dict, datasets, seed: int, cfg, index: int = 0):
        torch.set_num_threads(1)
        from tamp_ocp.policy import PolicySpec

        self.domain, expert = make_expert()
        self.planner = expert.planner  # labels D_task with its choices with train.extensions.planner_labels (PlannerLabeller)
        self.spec, self.seed, self.cfg = PolicySpec(**spec), seed, cfg
        self.sinks = (RemoteQueue(queues["Q_task"]), RemoteDataset(datasets, "D_task"), RemoteDataset(datasets, "D_neg"))
        if "Q_roll" in queues:  # part2=online: every episode to Q_roll too
            self.sinks += (RemoteRollouts(queues["Q_roll"], index * ROLLOUT_NUMBERS),)
        self.worker = None  # built with the first weights
        self.counts = {}  # a resumed run's saved counts, set on the worker once it is built

    def restore_counts(self, counts: dict) -> None:
        self.counts = dict(counts)
        if len(self.sinks) > 3:
            self.sinks[3].dropped = int(self.counts.get(Q_ROLL_REFUSED, 0))
        if self.worker is not None:
            self.worker.restore_counts(self.counts)

    def set_weights(self, task_weights, motion_weights):
        from tamp_ocp.policy import motion_controls, net_from_weights

        if self.worker is None:
            from tamp_ocp.envs import DomainEnv
            from tamp_ocp.workers import StructuredRollout

            self.task_net, self.motion_net = net_from_weights(self.spec, "task", task_weights), net_from_weights(self.spec, "motion", motion_weights)
            env = DomainEnv(self.domain, max_steps=self.cfg.rollouts.max_steps, seed=self.seed + 7)
            self.worker = StructuredRollout(self.domain, env, self.task_net, motion_controls(self.spec, self.motion_net), self.sinks, self.cfg,
                                            labeller=make_labeller(self.cfg, self.domain, self.planner, env, self.spec), seed=self.seed)
            self.worker.restore_counts(self.counts)
        else:  # the first call built the networks from these weights
            self.task_net.load_state_dict(task_weights)
            self.motion_net.load_state_dict(motion_weights)

    def run_for(self, seconds: float) -> dict:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if self.worker is None:
                time.sleep(0.2)  # no policy to roll out yet
                continue
            self.worker.step()
        return self.report()

    def last_rollout(self):
        """The last episode as a PolicyRollout (None before the first), for the run's ``rollouts/latest``."""
        from tamp_ocp.workers.part2 import episode_rollout

        w = self.worker
        return None if w is None or w.last_episode is None else episode_rollout(w.last_episode, w.episodes + w.free_episodes)

    def report(self) -> dict:
        """The cumulative counts, the same keys in every round (metrics.csv's header is the first round's)."""
        if self.worker is None:  # no weights yet (this run's first round, or a resumed run's)
            extensions = self.cfg.train.extensions
            counts = {k: self.counts.get(k, 0) for k in count_columns(extensions.planner_labels, extensions.free_rollouts > 0)}
        else:
            counts = self.worker.counts()
        if len(self.sinks) > 3:  # episodes the full Q_roll actor refused (counted here, where the push failed)
            counts[Q_ROLL_REFUSED] = self.sinks[3].dropped
        return counts


class _TrainerActor(_Actor):
    def __init__(self, kind: str, spec: dict, datasets, seed: int, cfg, separate: bool):
        torch.set_num_threads(1)
        if cfg.runtime.trainer_niceness:
            os.nice(cfg.runtime.trainer_niceness)  # runtime.trainer_niceness
        from tamp_ocp.policy import PolicySpec
        from tamp_ocp.workers import PolicyTrainer

        source = {"task": "D_task", "motion": "D_motion", "flat": "D_motion"}[kind]
        negatives = RemoteDataset(datasets, "D_neg", prefetch=16) if kind == "task" else None
        self.trainer = PolicyTrainer(kind, PolicySpec(**spec), RemoteDataset(datasets, source, prefetch=16), negatives, cfg=cfg,
                                     separate=separate, seed=seed)

    def run_for(self, seconds: float, steps_per_call: int) -> dict:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if len(self.trainer.dataset) == 0:
                time.sleep(0.2)
                continue
            self.trainer.step(steps_per_call)
        return {"steps": self.trainer.steps, "loss": self.trainer.last_loss}

    def weights(self):
        return self.trainer.weights()

    def state(self):
        return self.trainer.state()

    def load_state(self, state):
        self.trainer.load_state(state)


def summed_counts(motion: list[dict], rollouts: list[dict]) -> dict:
    """The planner and rollout actors' last reports, each kind summed over its actors (what a checkpoint keeps)."""
    return {"motion": {k: sum(m[k] for m in motion) for k in motion[0]} if motion else {},
            "rollouts": {k: sum(w[k] for w in rollouts) for k in rollouts[0]} if rollouts else {}}


class RayRuntime:
    def __init__(self, make_expert, domain, out_dir, cfg):
        """``make_expert()`` → (domain, expert): a picklable factory each planner actor calls for its own copy;
        ``cfg``: the run's :class:`~tamp_ocp.schema.Config`, sent to every actor (``cfg.runtime`` the actor counts,
        ``address``, ``num_cpus``, ``round_s``, ``plans_ahead`` and ``trainer_niceness``).

        ``runtime.trainer_niceness`` (0–19, an extension): on a machine with fewer cores than busy actors the
        trainers, which step without pause, take a share of the CPU equal to a planner's each (2 cores, 5 busy
        actors: two fifths); a higher niceness hands most of it to the planners and rollouts that make the data, and
        the trainers take what is left."""
        r, seed = cfg.runtime, cfg.seed
        self._worker_stats: tuple[list, list] = ([], [])  # the planners' and rollout workers' last reports
        self._task_stats: list[dict] = []  # the task planners' last reports
        if not ray.is_initialized():
            # Ray starts its workers at niceness 15: on a machine that also runs anything else the actors, which
            # are the whole job here, would starve (a worker import took 180 s instead of 16 s beside 5 busy jobs)
            os.environ.setdefault("RAY_worker_niceness", "0")
            # address null: a new local cluster ("local"), never one a stale /tmp/ray/ray_current_cluster names; its
            # GCS keeps the events of GCS_TASK_EVENTS task attempts (a cluster joined keeps its own setting)
            local = {} if r.address else {"_system_config": {"task_events_max_num_task_in_gcs": GCS_TASK_EVENTS}}
            ray.init(address=r.address or "local", num_cpus=r.num_cpus, include_dashboard=False, log_to_driver=False, **local)
        # every planner and rollout actor holds one CPU: more actors than CPUs would wait for one for ever
        rollout_workers = r.rollout_workers if cfg.structured_rollouts else 0
        needed, available = r.task_workers + r.motion_workers + rollout_workers, ray.cluster_resources().get("CPU", 0)
        if needed > available:
            ray.shutdown()
            raise ConfigError("runtime.num_cpus", r.num_cpus, f"at least {needed} (task_workers + motion_workers + rollout_workers)",
                              hint=f"the cluster has {available:g} CPUs for {needed} actors: set runtime.num_cpus={needed} "
                                   "(Ray then shares the cores) or use fewer workers")
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.domain, self.policy, self.feedback, self.round_s = domain, cfg.policy.name, cfg.feedback.name, r.round_s
        self.train_steps = cfg.train.steps_per_iteration
        self.checkpoint_every_s, self.snapshot_every_s = cfg.train.checkpoint_every_s, cfg.train.snapshot_every_s
        spec = domain.policy_spec()
        self.spec = spec
        # restarted by Ray after a death, calls to it retried once it is back (runtime.max_restarts)
        faults = {"max_restarts": r.max_restarts, "max_task_retries": -1 if r.max_restarts else 0}
        Q = ray.remote(num_cpus=0, **faults)(_QueueActor)
        self.queues = {"Q_task": Q.remote("Q_task", QUEUE_CAPACITY, cfg.train.extensions.q_task_ties), "Q_motion": Q.remote("Q_motion", QUEUE_CAPACITY)}
        if cfg.part2.online:  # Q_roll: the rollout workers' episodes, drained by the driver; Q_prob: what Part 2 plans first
            self.queues.update({"Q_roll": Q.remote("Q_roll", QUEUE_CAPACITY), "Q_prob": Q.remote("Q_prob", QUEUE_CAPACITY)})
        self.datasets = ray.remote(num_cpus=0, **faults)(_DatasetActor).remote(cfg.train, seed, str(self.out_dir / "datasets"), uuid.uuid4().hex)
        P = ray.remote(num_cpus=1, **faults)(_PlannerActor)
        self.task_planners = [P.remote("task", make_expert, self.queues, self.datasets, seed + i, cfg) for i in range(r.task_workers)]
        self.motion_planners = [P.remote("motion", make_expert, self.queues, self.datasets, seed + 100 + i, cfg) for i in range(r.motion_workers)]
        T = ray.remote(num_cpus=0, **faults)(_TrainerActor)  # trainers share the CPUs with the planners
        separate = cfg.policy.separate(domain)
        self.trainers = {k: T.remote(k, spec, self.datasets, seed, cfg, separate and k == "motion") for k in cfg.policy.kinds()}
        self.use_policy = cfg.use_motion_policy
        R = ray.remote(num_cpus=1, **faults)(_RolloutActor)
        self.rollout_workers = [R.remote(make_expert, spec, self.queues, self.datasets, seed + 200 + i, cfg, i) for i in range(rollout_workers)]
        # part2=online: the labeller and Algorithm 5 run in the driver, between rounds
        self.part2 = make_part2(domain, cfg, spec["obs_scale"], self.out_dir, RemoteQueue(self.queues["Q_prob"]), seed) if cfg.part2.online else None
        self.iteration, self.elapsed_s = 0, 0.0
        self.metrics_log = MetricsLog(self.out_dir, step_key="round")
        # supervision: each actor's process id, what the last checkpoint saved (put back into a restarted actor), the
        # last round's reports and sizes (what a death loses is counted against them), the faults counted so far
        self._pids = dict(zip(self.actors(), ray.get([h.pid.remote() for h in self.actors().values()])))
        self._saved = {"trainers": {}, "q_task": [], "sizes": {}}
        self._last = {"reports": {}, "sizes": {}, "steps": {}}
        self.faults = dict.fromkeys(FAULT_COLUMNS, 0)

    def actors(self) -> dict:
        """Every actor by (kind, name): the kinds of ``ACTOR_KINDS``."""
        return {**{("task_planner", i): a for i, a in enumerate(self.task_planners)}, **{("motion_planner", i): a for i, a in enumerate(self.motion_planners)},
                **{("rollout", i): a for i, a in enumerate(self.rollout_workers)}, **{("trainer", k): t for k, t in self.trainers.items()},
                ("dataset", "D"): self.datasets, **{("queue", name): q for name, q in self.queues.items()}}

    def heal(self) -> set:
        """Find the actors Ray restarted since the last look (a new process id), put back their state and count what
        was lost; return their keys. A planner or rollout worker gets its last reported counts; a trainer the last
        checkpoint's state; Q_task the last checkpoint's entries; the dataset actor has reloaded the last checkpoint's
        save by itself."""
        actors = self.actors()
        pids = dict(zip(actors, ray.get([h.pid.remote() for h in actors.values()])))  # a call to a restarting actor waits
        restarted = {key for key, pid in pids.items() if pid != self._pids.get(key)}
        for key in restarted:
            (kind, name), handle = key, actors[key]
            self.faults[f"restarts_{kind}"] += 1
            if kind in ("motion_planner", "rollout") and key in self._last["reports"]:
                ray.get(handle.restore_counts.remote(self._last["reports"][key]))
            elif kind == "trainer":
                state = self._saved["trainers"].get(name)
                if state is not None:
                    ray.get(handle.load_state.remote(state))
                self.faults["lost_train_steps"] += max(0, self._last["steps"].get(name, 0) - (state["steps"] if state else 0))
            elif kind == "dataset":
                self.faults["lost_rows"] += sum(max(0, self._last["sizes"].get(n, 0) - self._saved["sizes"].get(n, 0)) for n in DATASETS)
            elif kind == "queue":
                kept = self._saved["q_task"] if name == "Q_task" else []
                if kept:
                    ray.get(handle.restore.remote(kept))
                self.faults["lost_queue_items"] += max(0, self._last["sizes"].get(name, 0) - len(kept))
        self._pids = pids
        return restarted

    def run(self, budget_s: float | None = None, max_iterations: int | None = None, progress: bool = True) -> dict:
        """Rounds until ``budget_s`` of wall time (counted from the run's start, across resumes) or
        ``max_iterations`` rounds."""
        if budget_s is None and max_iterations is None:
            raise ValueError("give a wall budget (budget.minutes) or a number of rounds (budget.iterations)")
        start, saves = time.perf_counter() - self.elapsed_s, PeriodicSaves(self.checkpoint_every_s, self.snapshot_every_s)
        stats = {}
        while (budget_s is None or time.perf_counter() - start < budget_s) and (max_iterations is None or self.iteration < max_iterations):
            r = self.round_s if budget_s is None else min(self.round_s, budget_s - (time.perf_counter() - start))
            planners, workers = self.task_planners + self.motion_planners, self.rollout_workers
            working = [a.run_for.remote(r) for a in planners + workers]
            trained = ray.get([t.run_for.remote(r, self.train_steps) for t in self.trainers.values()])
            # a planner or rollout ends its round after its current plan or episode: train until the last one does
            while working and len(ray.wait(working, num_returns=len(working), timeout=0)[0]) < len(working):
                trained = ray.get([t.run_for.remote(1.0, self.train_steps) for t in self.trainers.values()])
            results = ray.get(working) + trained
            # an actor restarted during the round: its report is the new process's; keep the last one, put back its state
            keys = [k for k in self.actors() if k[0] in ("task_planner", "motion_planner", "rollout", "trainer")]  # the order of results
            restarted = self.heal()
            for i, key in enumerate(keys):
                if key in restarted and key[0] in ("motion_planner", "rollout") and key in self._last["reports"]:
                    results[i] = self._last["reports"][key]
                elif key in restarted and key[0] == "trainer":
                    state = self._saved["trainers"].get(key[1])
                    results[i] = {"steps": state["steps"] if state else 0, "loss": None}
            self._last["reports"].update((key, r_) for key, r_ in zip(keys, results) if key[0] in ("motion_planner", "rollout"))
            self._last["steps"].update((key[1], r_["steps"]) for key, r_ in zip(keys, results) if key[0] == "trainer")
            motion = results[len(self.task_planners):len(planners)]
            rollouts = results[len(planners):len(planners) + len(workers)]
            if self.use_policy or self.rollout_workers:
                motion_ref = ray.put(ray.get(self.trainers["motion"].weights.remote()))  # once into the object store
                if self.use_policy:
                    ray.get([m.set_motion_weights.remote(motion_ref) for m in self.motion_planners])
                if self.rollout_workers and all(t["steps"] > 0 for t in results[-len(self.trainers):]):
                    task_ref = ray.put(ray.get(self.trainers["task"].weights.remote()))
                    ray.get([w.set_weights.remote(task_ref, motion_ref) for w in self.rollout_workers])
            if self.part2 is not None:
                self._step_part2()
            self.iteration += 1
            self.elapsed_s = time.perf_counter() - start
            self._worker_stats = motion, rollouts
            self._task_stats = results[:len(self.task_planners)]
            totals = summed_counts(*self._worker_stats)
            motion = totals["motion"]
            steps = motion.get("supervised_steps", 0)
            stats = {"round": self.iteration, "elapsed_s": round(self.elapsed_s, 2), "supervised_steps": steps,
                     "supervision_steps_per_s": steps / self.elapsed_s, "plans_done": motion.get("plans_done", 0),
                     "refine_s_per_step": motion.get("refinement_time_s", 0.0) / max(steps, 1),
                     "plans_failed": motion.get("plans_failed", 0), "cold_fallbacks": motion.get("cold_fallbacks", 0),
                     "problems_abandoned": motion.get("problems_abandoned", 0), "unstable_problems": motion.get("unstable_problems", 0),
                     **{k: motion.get(k, 0) for k in ORIGIN_COUNTS},
                     **{name: ray.get(self.datasets.size.remote(name)) for name in ("D_motion", "D_task", "D_neg")},
                     **{name: ray.get(q.size.remote()) for name, q in self.queues.items()},
                     **totals["rollouts"],
                     # the task planners' calls answered from the plan cache (since the run or its last resume started)
                     "task_plan_cache_hits": sum(t["plan_cache_hits"] for t in self._task_stats),
                     "task_plan_calls": sum(t["plan_calls"] for t in self._task_stats),
                     **{f"steps_{k}": v["steps"] for k, v in zip(self.trainers, results[-len(self.trainers):])}, **self.faults,
                     **(self.part2.counts() if self.part2 is not None else {})}
            self._last["sizes"] = {k: stats[k] for k in (*DATASETS, *self.queues)}
            self.metrics_log.write(stats)
            if progress:
                print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in stats.items()), flush=True)
            saves.after_step(self)
        self.checkpoint()
        self.metrics_log.close()
        return stats

    def _step_part2(self) -> None:
        """Drain Q_roll's actor into the driver's Q_roll (oldest first), then one step of the labeller and Algorithm 5."""
        while (rollout := ray.get(self.queues["Q_roll"].pop.remote())) is not None:
            self.part2.q_roll.push(rollout)
        self.part2.step()

    def snapshot(self) -> Path:
        return write_snapshot(self.out_dir, self.iteration, self.elapsed_s, self.policy, self.spec,
                              {k: ray.get(t.weights.remote()) for k, t in self.trainers.items()})

    def checkpoint(self) -> Path:
        self.heal()  # a trainer restarted since the round would otherwise save its fresh weights
        ray.get(self.datasets.save.remote(str(self.out_dir / "datasets")))
        if self.rollout_workers:  # the first worker's newest episode, for the viewer of the run (python -m viz RUN)
            latest = ray.get(self.rollout_workers[0].last_rollout.remote())
            if latest is not None:
                save_rollouts(self.out_dir / "rollouts" / LATEST, self.domain, [latest], LATEST_KEPT)
        state = {"iteration": self.iteration, "elapsed_s": self.elapsed_s, "policy": self.policy, "feedback": self.feedback,
                 "spec": self.spec, "trainers": {k: ray.get(t.state.remote()) for k, t in self.trainers.items()},
                 "q_task": ray.get(self.queues["Q_task"].entries.remote()), "worker_counts": summed_counts(*self._worker_stats),
                 "faults": dict(self.faults)}
        if self.part2 is not None:
            state["part2"] = self.part2.state()
        self._keep(state)
        buf = io.BytesIO()
        torch.save(state, buf)
        return atomic_write_bytes(self.out_dir / CHECKPOINT, buf.getvalue())

    def _keep(self, state: dict) -> None:
        """What a restarted actor gets back: the checkpoint's trainers and Q_task, and its dataset sizes."""
        self._saved = {"trainers": state["trainers"], "q_task": state.get("q_task", []),
                       "sizes": {n: ray.get(self.datasets.size.remote(n)) for n in DATASETS}}

    def resume(self, run_dir: str | Path) -> None:
        """Continue a killed run from its checkpoint: datasets, trainers (weights, optimiser, step counts), Q_task,
        round count and elapsed time. Rows written after the checkpoint's dataset save are lost, none before."""
        run_dir = Path(run_dir)
        state = load_checkpoint(run_dir / CHECKPOINT)
        check_resumable(run_dir, state["spec"], self.spec)
        try:
            ray.get(self.datasets.load.remote(str(run_dir / "datasets"), self.spec["obs_dim"]))
        except ray.exceptions.RayTaskError as e:  # a damaged or foreign folder: the actor's DatasetError, without Ray's trace
            raise e.cause from None
        ray.get([t.load_state.remote(state["trainers"][k]) for k, t in self.trainers.items()])
        ray.get(self.queues["Q_task"].restore.remote(state.get("q_task", [])))
        self.iteration, self.elapsed_s = state["iteration"], state["elapsed_s"]
        # the workers' counts are cumulative: the first of each kind continues the saved totals (a checkpoint from
        # before they were saved resumes them from 0)
        counts = state.get("worker_counts", {"motion": {}, "rollouts": {}})
        if counts["motion"]:
            ray.get(self.motion_planners[0].restore_counts.remote(counts["motion"]))
        if counts["rollouts"] and self.rollout_workers:
            ray.get(self.rollout_workers[0].restore_counts.remote(counts["rollouts"]))
        self._worker_stats = ([counts["motion"]] if counts["motion"] else [], [counts["rollouts"]] if counts["rollouts"] and self.rollout_workers else [])
        if counts["motion"]:
            self._last["reports"][("motion_planner", 0)] = counts["motion"]
        if counts["rollouts"] and self.rollout_workers:
            self._last["reports"][("rollout", 0)] = counts["rollouts"]
        self.faults.update(state.get("faults", {}))
        if self.part2 is not None and "part2" in state:
            self.part2.load_state(state["part2"], run_dir)
        # the dataset actor reloads only its own run's save: make this run's folder hold what was resumed
        ray.get(self.datasets.save.remote(str(self.out_dir / "datasets")))
        self._keep(state)

    def shutdown(self) -> None:
        ray.shutdown()

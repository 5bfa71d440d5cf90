"""The configuration schema: one dataclass per concern, the only place a default is written.

``conf/`` holds the Hydra config groups; each group's options start from one of these dataclasses (registered in
Hydra's ConfigStore by :func:`tamp_ocp.config.register_configs`) and set only what differs from it, and an experiment
file (``conf/experiment/``) names a reproducible run. Hydra checks the keys and the types; each dataclass checks its
values in ``__post_init__`` (run when :func:`tamp_ocp.config.load_config` or ``run.py`` turns the composed config into
these objects) and raises :class:`~tamp_ocp.errors.ConfigError` naming the key, the value and what is valid.

The report's algorithm is what the defaults run. What the report does not have is grouped under
``train.extensions`` (:class:`TrainExtensions`) or commented as an extension where it belongs to another concern
(``domain.plan_order``, ``policy.*_members``, ``eval.switch_margin``, ``runtime.trainer_niceness``); each names the
section of ``docs/notes/learning_pick2d.md`` that measured it.

Library-level options keep their own dataclasses and defaults where the library defines them (the solvers'
``SqpOptions`` / ``IpoptOptions``, the planner, the domains' OCP parameters): the config holds only the values a run
changes, as ``options`` / ``ocp`` dictionaries checked against those dataclasses' fields (:func:`options_of`).

This module imports nothing of tamp_ocp but its errors, so every layer can take these objects.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Optional

from tamp_ocp.errors import ConfigError

MODES = ("plan", "train", "eval")
FEEDBACK = ("none", "motion", "task", "full")
PART2 = ("none", "offline", "online", "online_classifier")
LABELLERS = ("person", "scripted")
POLICIES = ("hierarchical", "flat", "ppo")
RUNTIMES = ("inline", "ray")
SOLVERS = ("sqp", "ipopt")
PLAN_ORDERS = ("planner", "unblocked_legs")
POLICY_ROLLOUTS = ("kinematic", "simulator")
Q_TASK_TIES = ("oldest", "newest")
NEGATIVE_BLAME = ("choice", "culprit")
LABEL_TIES = ("followed", "planner")


# -- checks: each raises ConfigError naming the key, the value and the valid range --------------------------------
def check_positive(key: str, value, integer: bool = False) -> None:
    """``value`` > 0 (a whole number when ``integer``)."""
    if integer and (isinstance(value, bool) or not isinstance(value, int)):
        raise ConfigError(key, value, "an integer ≥ 1")
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0 and math.isfinite(value)):
        raise ConfigError(key, value, "an integer ≥ 1" if integer else "a number > 0")


def check_range(key: str, value, low: float, high: float, *, open_high: bool = False, hint: str | None = None) -> None:
    """``low`` ≤ ``value`` ≤ ``high`` (< ``high`` with ``open_high``)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and low <= value and (value < high if open_high else value <= high)
    if not ok:
        raise ConfigError(key, value, f"a number in [{low:g}, {high:g}{')' if open_high else ']'}", hint=hint)


def check_choice(key: str, value, choices) -> None:
    if value not in choices:
        raise ConfigError(key, value, choices)


def check_hidden(key: str, widths) -> None:
    if not widths or not all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in widths):
        raise ConfigError(key, list(widths or []), "a list of hidden-layer widths ≥ 1, e.g. [96, 96]")


def options_of(cls, values: dict | None, key: str, base: dict | None = None):
    """``cls`` (a library dataclass) built from its defaults, then ``base``, then ``values`` (the config's overrides).
    An unknown name raises :class:`ConfigError` listing ``cls``'s fields; a value is converted to its field's type
    when that is a plain int, float, str or bool (a wrong one raises naming the key)."""
    merged = {**(base or {}), **(values or {})}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for name, value in merged.items():
        if name not in fields:
            raise ConfigError(f"{key}.{name}", value, sorted(fields), hint=f"the fields of {cls.__name__}")
        kind = fields[name].type if isinstance(fields[name].type, str) else getattr(fields[name].type, "__name__", "")
        convert = {"int": int, "float": float, "str": str, "bool": bool}.get(kind)
        if convert is not None:
            if kind in ("int", "float") and isinstance(value, bool) or kind == "bool" and not isinstance(value, bool):
                raise ConfigError(f"{key}.{name}", value, f"a {kind}")
            try:
                value = convert(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{key}.{name}", value, f"a {kind}") from None
        out[name] = value
    return cls(**out)


# -- domains (the domain classes inherit these: their options are these fields) -----------------------------------
@dataclass
class Pick2DConfig:
    """pick2d (dm_control) options. ``n_objects``: 1–5 (checked by the domain); ``control_dt``: s per control step,
    the OCP knot spacing; ``ocp``: overrides of ``Pick2DOcpParams`` (tamp_ocp/domains/pick2d/actions.py)."""

    name: str = "pick2d"
    n_objects: int = 1
    control_dt: float = 0.1
    ocp: dict[str, Any] = field(default_factory=dict)
    binary_gripper: bool = True  # policies execute the gripper command as its sign (±1), as the planner commands it
    # extension: unblocked_legs reorders the plan's objects (docs/notes/learning_pick2d.md#the-order-of-the-objects-domainplan_order)
    plan_order: str = "planner"

    def __post_init__(self):
        check_positive("domain.control_dt", self.control_dt)
        check_choice("domain.plan_order", self.plan_order, PLAN_ORDERS)


@dataclass
class RobosuiteConfig:
    """robosuite PickPlace (Sawyer) options. ``n_objects``: the first 1–4 of cereal, milk, bread, can (null with
    ``objects``: as many as listed; both null: 1); ``control_dt``: robosuite's 20 Hz; ``ocp``: overrides of
    ``RobosuiteOcpParams`` (tamp_ocp/domains/robosuite/actions.py); ``policy_rollout``: the motion policy's rollout
    that initialises an OCP integrated on the Pinocchio model (tamp_ocp/domains/robosuite/kinematic.py) or stepped
    in MuJoCo."""

    name: str = "robosuite"
    n_objects: Optional[int] = None
    objects: Optional[list[str]] = None
    control_dt: float = 0.05
    ocp: dict[str, Any] = field(default_factory=dict)
    policy_rollout: str = "kinematic"  # where π_motion's rollout that initialises an OCP runs: kinematic (Pinocchio) | simulator
    # rad: ready(o) needs the fingers' closing axis within this of o's narrow side; null: READY_YAW (0.15) of
    # tamp_ocp/domains/robosuite/symbolic.py (docs/notes/learning_robosuite.md#two-objects-where-the-policy-stops)
    ready_yaw: Optional[float] = None

    def __post_init__(self):
        check_positive("domain.control_dt", self.control_dt)
        check_choice("domain.policy_rollout", self.policy_rollout, POLICY_ROLLOUTS)
        if self.ready_yaw is not None:
            check_range("domain.ready_yaw", self.ready_yaw, 0.0, math.pi / 2)


# -- planning -------------------------------------------------------------------------------------------------------
@dataclass
class PlannerConfig:
    """The task planner (``tamp_ocp.task.make_planner``); ``options``: overrides of its dataclass fields."""

    name: str = "fast_downward"
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class OcpConfig:
    """The trajectory optimiser: ``sqp`` (trust-region SQP, qpOASES subproblems) or ``ipopt``; ``options``:
    overrides of ``SqpOptions`` / ``IpoptOptions`` (tamp_ocp/ocp/solvers.py)."""

    solver: str = "sqp"
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        check_choice("ocp.solver", self.solver, SOLVERS)


@dataclass
class TampConfig:
    max_replans: int = 5  # replans after failed refinements before a problem is abandoned

    def __post_init__(self):
        check_range("tamp.max_replans", self.max_replans, 0, math.inf)


# -- learning ---------------------------------------------------------------------------------------------------------
@dataclass
class FeedbackConfig:
    """Which of the report's loops close: ``none`` (behaviour cloning), ``motion`` (policy rollouts initialise the
    OCP, with the deviation cost), ``task`` (structured rollouts), ``full`` (both). ``random``: the report's random
    task-feedback baseline (random visited states instead of the structured ones)."""

    name: str = "none"
    random: bool = False

    def __post_init__(self):
        check_choice("feedback", self.name, FEEDBACK)
        if self.random and self.name != "task":
            raise ConfigError("feedback.random", self.random, "false unless feedback=task", hint="use feedback=random_task")

    @property
    def motion_init(self) -> bool:
        return self.name in ("motion", "full")

    @property
    def structured_rollouts(self) -> bool:
        return self.name in ("task", "full")


@dataclass
class Part2Config:
    """Part 2 of the report (§2.3–2.4, Algorithms 5–8).

    - ``none``: not used.
    - ``offline``: the states a person marked in ``labels`` (a labels file from ``python -m viz --label``) are
      planned first, in the file's order, before Q_task and new problems (:class:`~tamp_ocp.workers.ProblemSampler`).
    - ``online``: the structured rollouts' episodes go to Q_roll. A labeller marks them while the run trains, and the
      marked states go to Q_label and are planned first. ``labeller=person``: the episodes are written to
      ``RUN/rollouts/live`` and a person labels them with ``python -m viz --label RUN``; the run reads what they append
      to ``RUN/labels.jsonl``. ``labeller=scripted``: :class:`~tamp_ocp.workers.ScriptedLabeller` plays the person in
      the run (tests, benchmarks); its marks go to ``RUN/labels.jsonl`` too.
    - ``online_classifier``: ``online``, and a :class:`~tamp_ocp.policy.MistakeClassifier` trained on D_class (the
      labelled states) ranks every state of each new episode. Its ``top_n`` likeliest pre-mistake states are planned
      after the labelled ones and before Q_task and P.

    ``scripted_threshold`` (m), ``scripted_noise`` and ``scripted_delay``: the scripted labeller's settings.
    ``classifier_steps``: gradient steps per iteration (inline) or per driver round (Ray), at ``classifier_lr``, from
    ``classifier_min_rows`` rows of D_class on. ``q_roll_capacity``: episodes Q_roll keeps for the labeller, the
    newest (older ones are dropped and counted, ``q_roll_dropped``)."""

    name: str = "none"
    labels: Optional[str] = None
    labeller: str = "person"
    scripted_threshold: float = 0.3
    scripted_noise: float = 0.0
    scripted_delay: int = 0
    top_n: int = 2
    classifier_steps: int = 20
    classifier_lr: float = 2e-4
    classifier_min_rows: int = 12
    q_roll_capacity: int = 20

    def __post_init__(self):
        check_choice("part2", self.name, PART2)
        check_choice("part2.labeller", self.labeller, LABELLERS)
        check_positive("part2.scripted_threshold", self.scripted_threshold)
        check_range("part2.scripted_noise", self.scripted_noise, 0.0, 1.0)
        check_range("part2.scripted_delay", self.scripted_delay, 0, 100)
        check_range("part2.top_n", self.top_n, 0, 1000)
        check_range("part2.classifier_steps", self.classifier_steps, 0, 100_000)
        check_positive("part2.classifier_lr", self.classifier_lr)
        check_positive("part2.classifier_min_rows", self.classifier_min_rows, integer=True)
        check_positive("part2.q_roll_capacity", self.q_roll_capacity, integer=True)

    @property
    def online(self) -> bool:
        return self.name in ("online", "online_classifier")

    @property
    def classifier(self) -> bool:
        return self.name == "online_classifier"


@dataclass
class PPOConfig:
    """The PPO baseline (``policy=ppo``; report §1.4.3, Stable Baselines' PPO with its defaults), trained by
    :class:`~tamp_ocp.runtime.ppo.PPORuntime` on the reward of :class:`~tamp_ocp.envs.DomainEnv` (the decrease of the
    summed object–goal distance). The defaults are Stable Baselines 3's: ``steps`` per environment per update,
    ``epochs`` passes over each batch in minibatches of ``minibatch``, clipping ``clip``, discount ``gamma``, GAE
    ``lmbda``, entropy and value coefficients, gradient-norm clip, Adam at ``lr``, 2 × 64 tanh MLPs. ``envs``:
    environments stepped in parallel (their own processes when more than one: TorchRL's ``ParallelEnv``)."""

    steps: int = 2048
    epochs: int = 10
    minibatch: int = 64
    clip: float = 0.2
    gamma: float = 0.99
    lmbda: float = 0.95
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    lr: float = 3e-4
    hidden: list[int] = field(default_factory=lambda: [64, 64])
    envs: int = 2

    def __post_init__(self):
        for key in ("steps", "epochs", "minibatch", "envs"):
            check_positive(f"policy.ppo.{key}", getattr(self, key), integer=True)
        for key in ("clip", "lr", "max_grad_norm"):
            check_positive(f"policy.ppo.{key}", getattr(self, key))
        check_range("policy.ppo.gamma", self.gamma, 0.0, 1.0)
        check_range("policy.ppo.lmbda", self.lmbda, 0.0, 1.0)
        check_range("policy.ppo.entropy_coef", self.entropy_coef, 0.0, 10.0)
        check_range("policy.ppo.value_coef", self.value_coef, 0.0, 10.0)
        check_hidden("policy.ppo.hidden", self.hidden)


@dataclass
class PolicyConfig:
    """The policy structure and its networks (Appendix A: 2 hidden layers; Adam at 2e-4).
    ``separate_motion_nets``: one stage-2 net per action (true) or one conditioned on the action; null: the domain's
    choice (conditioned for pick2d, one per action for robosuite). ``*_members`` > 1 (extension): that network as an
    ensemble of as many, each on its own loss, outputs averaged
    (docs/notes/learning_pick2d.md#ensembles-of-two-policytask_members-policymotion_members)."""

    name: str = "hierarchical"
    separate_motion_nets: Optional[bool] = None
    task_hidden: list[int] = field(default_factory=lambda: [96, 96])
    motion_hidden: list[int] = field(default_factory=lambda: [64, 64])
    flat_hidden: list[int] = field(default_factory=lambda: [96, 96])
    task_lr: float = 2e-4
    motion_lr: float = 2e-4
    flat_lr: float = 2e-4
    task_members: int = 1
    motion_members: int = 1
    ppo: Optional[PPOConfig] = None  # policy=ppo only (conf/policy/ppo.yaml sets it): the others do not show it

    def __post_init__(self):
        check_choice("policy", self.name, POLICIES)
        if self.name == "ppo" and self.ppo is None:
            self.ppo = PPOConfig()
        for kind in ("task", "motion", "flat"):
            check_hidden(f"policy.{kind}_hidden", getattr(self, f"{kind}_hidden"))
            check_positive(f"policy.{kind}_lr", getattr(self, f"{kind}_lr"))
        for kind in ("task", "motion"):
            check_positive(f"policy.{kind}_members", getattr(self, f"{kind}_members"), integer=True)

    def kinds(self) -> tuple[str, ...]:
        """The trainers' networks: ('task', 'motion') for the hierarchical policy, ('flat',) for the flat one, ('ppo',)
        for PPO (its actor; the critic is saved beside it)."""
        return {"hierarchical": ("task", "motion"), "flat": ("flat",), "ppo": ("ppo",)}[self.name]

    def separate(self, domain) -> bool:
        """Whether stage 2 is one net per action: ``separate_motion_nets``, or where null the domain's choice."""
        return bool(getattr(domain, "separate_motion_nets", False) if self.separate_motion_nets is None else self.separate_motion_nets)

    def hidden(self, kind: str) -> tuple[int, ...]:
        return tuple(getattr(self, f"{kind}_hidden"))

    def lr(self, kind: str) -> float:
        return float(getattr(self, f"{kind}_lr"))

    def members(self, kind: str) -> int:
        return int(getattr(self, f"{kind}_members", 1))


@dataclass
class TrainExtensions:
    """What the learning loop does beyond the report; each comment names the section of docs/notes/learning_pick2d.md
    that measured it."""

    negative_blame: str = "choice"  # culprit: a negative lowers only the heads it differs in (#negatives-recovery-pushes-the-rollouts-labels)
    recovery_pushes: int = 0  # a failed rollout also pushes states from inside its failed action (same section)
    planner_labels: bool = False  # rollouts label every step with the task planner's choice (#planner-labels-trainextensionsplanner_labels)
    # planner: an equally short choice is kept only where it is the planner's (#equal-choices-in-the-planner-labels-trainextensionsplanner_label_ties)
    planner_label_ties: str = "followed"
    free_rollouts: float = 0.0  # fraction of rollouts run as evaluation, planner-labelled (#free-rollouts-trainextensionsfree_rollouts)
    q_task_ties: str = "oldest"  # newest: Q_task serves equal priorities newest first (#q_task-order-and-the-shove-check-configuration-s)
    shove_tolerance: Optional[float] = None  # m: a rollout whose free objects travel this far is pushed back (same section)
    ema_decay: Optional[float] = None  # the trainers publish a moving average of their weights (#weight-averaging-trainextensionsema_decay)
    # the expert's executions perturbed, the clean commands kept as labels (docs/notes/learning_robosuite.md#execution-noise-trainextensionsexecution_noise)
    execution_noise: float = 0.0

    def __post_init__(self):
        key = "train.extensions"
        check_choice(f"{key}.negative_blame", self.negative_blame, NEGATIVE_BLAME)
        check_range(f"{key}.recovery_pushes", self.recovery_pushes, 0, 100)
        check_choice(f"{key}.planner_label_ties", self.planner_label_ties, LABEL_TIES)
        check_range(f"{key}.free_rollouts", self.free_rollouts, 0.0, 1.0)
        if self.free_rollouts > 0 and not self.planner_labels:
            raise ConfigError(f"{key}.free_rollouts", self.free_rollouts, "0 without train.extensions.planner_labels",
                              hint="free episodes are labelled by the task planner only: add train.extensions.planner_labels=true")
        check_choice(f"{key}.q_task_ties", self.q_task_ties, Q_TASK_TIES)
        if self.shove_tolerance is not None:
            check_positive(f"{key}.shove_tolerance", self.shove_tolerance)
        if self.ema_decay is not None:
            check_range(f"{key}.ema_decay", self.ema_decay, 0.0, 1.0, open_high=True, hint="e.g. 0.999, or null for none")
        check_range(f"{key}.execution_noise", self.execution_noise, 0.0, 1.0, hint="std of the perturbation in control units, e.g. 0.3; 0: none")


@dataclass
class TrainConfig:
    """The trainers and the datasets (report §1.3, Appendix A)."""

    steps_per_iteration: int = 40  # gradient steps per trainer per inline iteration (Ray: per call to the trainers)
    batch_size: int = 128  # rows per gradient step, per network
    p_new: float = 0.5  # probability that a planner takes a new problem rather than one from Q_task
    deviation_weight: float = 0.1  # weight of ||tau - tau_hat||_A^2 when the motion policy initialises the OCP
    negative_weight: float = 0.1  # weight of the D_neg term in the task loss
    task_mix: dict[str, float] = field(default_factory=lambda: {"optimal": 1.0, "rollout": 1.0})  # D_task's sources
    dataset_capacity: int = 200_000  # rows per source each dataset keeps (the oldest are overwritten)
    checkpoint_every_s: float = 60.0  # datasets and checkpoint.pt saved this often (s; 0: every iteration)
    snapshot_every_s: Optional[float] = None  # also keep the policy weights this often (s), for bench accel
    extensions: TrainExtensions = field(default_factory=TrainExtensions)

    def __post_init__(self):
        check_positive("train.steps_per_iteration", self.steps_per_iteration, integer=True)
        check_positive("train.batch_size", self.batch_size, integer=True)
        check_range("train.p_new", self.p_new, 0.0, 1.0)
        check_range("train.deviation_weight", self.deviation_weight, 0.0, math.inf, open_high=True)
        check_range("train.negative_weight", self.negative_weight, 0.0, math.inf, open_high=True)
        if not self.task_mix or any(not (isinstance(w, (int, float)) and w >= 0) for w in self.task_mix.values()) \
                or set(self.task_mix) - {"optimal", "rollout"}:
            raise ConfigError("train.task_mix", dict(self.task_mix), "weights ≥ 0 for optimal and rollout")
        check_positive("train.dataset_capacity", self.dataset_capacity, integer=True)
        check_range("train.checkpoint_every_s", self.checkpoint_every_s, 0.0, math.inf, open_high=True, hint="0: after every iteration")
        if self.snapshot_every_s is not None:
            check_positive("train.snapshot_every_s", self.snapshot_every_s)


@dataclass
class RolloutConfig:
    """The structured rollouts (Algorithm 4): λ, η and the episode length."""

    max_steps: int = 300  # control steps per episode
    temperature: float = 1.0  # λ: the task policy's sampling temperature
    eta: float = 0.5  # λ ← η·λ on every rejected proposal

    def __post_init__(self):
        check_positive("rollouts.max_steps", self.max_steps, integer=True)
        check_positive("rollouts.temperature", self.temperature)
        check_range("rollouts.eta", self.eta, 0.0, 1.0, open_high=False)


@dataclass
class BudgetConfig:
    minutes: Optional[float] = 1.0  # wall-clock training budget (mode=train)
    iterations: Optional[int] = None  # or a number of inline iterations / Ray rounds

    def __post_init__(self):
        if self.minutes is None and self.iterations is None:
            raise ConfigError("budget.minutes", None, "a number of minutes > 0, or budget.iterations", hint="give one of them")
        if self.minutes is not None:
            check_positive("budget.minutes", self.minutes)
        if self.iterations is not None:
            check_positive("budget.iterations", self.iterations, integer=True)


@dataclass
class EvalConfig:
    problems: int = 20  # held-out problems (mode=eval)
    max_steps: int = 300  # control steps per episode
    seed_offset: int = 1_000_000  # the problems' seeds start here (training never samples them)
    # extension, nats: keep the last task choice unless the new one is this much likelier
    # (docs/notes/learning_pick2d.md#holding-the-last-choice-evalswitch_margin)
    switch_margin: float = 0.0
    record: int = 0  # the first this many episodes saved as RUN/rollouts/rollout_<seed>.npz (the viewer's labelling mode)
    # mode=train: after training, every snapshot and the final checkpoint alone on eval.problems held-out problems,
    # RUN/progress.json (success against training time; python -m tamp_ocp.report draws a sweep's)
    after_training: bool = False

    def __post_init__(self):
        check_positive("eval.problems", self.problems, integer=True)
        check_range("eval.record", self.record, 0, math.inf, hint="0: none saved; e.g. 20 for a labelling session")
        check_positive("eval.max_steps", self.max_steps, integer=True)
        check_range("eval.seed_offset", self.seed_offset, 0, math.inf)
        check_range("eval.switch_margin", self.switch_margin, 0.0, math.inf, open_high=True,
                    hint="0: the task policy's argmax at every step (the report); e.g. 1.0")


# -- runtimes ---------------------------------------------------------------------------------------------------------
@dataclass
class InlineConfig:
    """Every worker in one process, round-robin, reproducible for a seed."""

    name: str = "inline"
    torch_threads: int = 1  # the networks are small: more threads contend with the simulator and the solver
    rollout_every: int = 2  # one structured rollout every N iterations

    def __post_init__(self):
        check_positive("runtime.torch_threads", self.torch_threads, integer=True)
        check_positive("runtime.rollout_every", self.rollout_every, integer=True)


@dataclass
class RayConfig:
    """Workers as Ray actors, datasets and queues in actors, weights through the object store."""

    name: str = "ray"
    address: Optional[str] = None  # "auto" joins a running cluster; null starts a local one
    num_cpus: Optional[int] = None  # local cluster size (null: every core)
    task_workers: int = 1
    motion_workers: int = 1
    rollout_workers: int = 1  # structured rollouts (feedback=task|full)
    round_s: float = 10.0  # seconds between weight broadcasts
    plans_ahead: int = 2  # plans per motion worker kept waiting in Q_motion (the task planners pause beyond)
    # extension: the trainers' Unix niceness, > 0 leaves the planners more CPU
    # (docs/notes/learning_pick2d.md#trainer-niceness-runtimetrainer_niceness)
    trainer_niceness: int = 0
    # each actor restarted up to this many times after its process dies, its state put back (0: a death ends the run)
    max_restarts: int = 3

    def __post_init__(self):
        check_range("runtime.max_restarts", self.max_restarts, 0, math.inf)
        if self.num_cpus is not None:
            check_positive("runtime.num_cpus", self.num_cpus, integer=True)
        for key in ("task_workers", "motion_workers", "plans_ahead"):
            check_positive(f"runtime.{key}", getattr(self, key), integer=True)
        check_range("runtime.rollout_workers", self.rollout_workers, 0, math.inf)
        check_positive("runtime.round_s", self.round_s)
        check_range("runtime.trainer_niceness", self.trainer_niceness, 0, 19,
                    hint="0 shares the CPU equally with the planners; 5 gives the trainers about a third of a planner's share")


# -- the whole run ------------------------------------------------------------------------------------------------------
@dataclass
class Config:
    """One run: ``python run.py`` composes it from conf/ (``tamp_ocp.config.load_config`` does the same in Python).
    The group nodes (``domain``, ``planner``, ``ocp``, ``feedback``, ``part2``, ``policy``, ``runtime``) are filled by the
    defaults list of conf/config.yaml."""

    mode: str = "train"  # train: the learning loop | plan: one problem with the TAMP expert | eval: a checkpoint alone
    seed: int = 0  # the run's seed (mode=plan: the problem's)
    resume: Optional[str] = None  # a run directory to continue
    checkpoint: Optional[str] = None  # mode=eval: a run directory or a .pt file
    domain: Any = None
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    ocp: OcpConfig = field(default_factory=OcpConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    part2: Part2Config = field(default_factory=Part2Config)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    runtime: Any = None
    tamp: TampConfig = field(default_factory=TampConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    rollouts: RolloutConfig = field(default_factory=RolloutConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    def __post_init__(self):
        check_choice("mode", self.mode, MODES)
        if self.policy.name in ("flat", "ppo") and self.feedback.name != "none":
            # said, not dropped: a flat run asked for feedback would otherwise train as feedback=none under another name
            raise ConfigError("feedback", self.feedback.name, f"none while policy={self.policy.name}",
                              hint=f"the {self.policy.name} baseline takes no feedback (structured rollouts need π_task, the OCP warm "
                                   f"start a π_motion rollout): use feedback=none with policy={self.policy.name}, or policy=hierarchical")
        if self.policy.name == "ppo" and self.runtime.name != "inline":
            raise ConfigError("runtime", self.runtime.name, "inline while policy=ppo",
                              hint="PPO runs in one process and steps policy.ppo.envs environments in parallel processes of its own")
        if self.part2.online and not self.feedback.structured_rollouts:
            raise ConfigError("feedback", self.feedback.name, "task or full while part2=" + self.part2.name,
                              hint="the online labeller watches the structured rollouts' episodes: use feedback=full (or task)")

    @property
    def use_motion_policy(self) -> bool:
        """Whether the motion planners initialise their OCPs from π_motion rollouts (feedback motion / full)."""
        return self.feedback.motion_init and self.policy.name == "hierarchical"

    @property
    def structured_rollouts(self) -> bool:
        """Whether structured-rollout workers run (feedback task / full, with a task policy to roll out)."""
        return self.feedback.structured_rollouts and self.policy.name == "hierarchical"

    @property
    def budget_s(self) -> float | None:
        return None if self.budget.minutes is None else 60.0 * float(self.budget.minutes)

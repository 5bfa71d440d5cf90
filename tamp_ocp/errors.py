"""One root for every error tamp_ocp raises; each subclass carries context and says what to do."""

from __future__ import annotations

from typing import Any, Iterable


class TampOcpError(Exception):
    """Root of all tamp_ocp errors. ``hint`` tells the user what to do about it."""

    hint: str = ""

    def __init__(self, message: str, *, hint: str | None = None):
        self.message = message
        if hint is not None:
            self.hint = hint
        super().__init__(f"{message}" + (f" (fix: {self.hint})" if self.hint else ""))


class ConfigError(TampOcpError, ValueError):
    """A configuration value is unknown or out of range."""

    def __init__(self, key: str, value: Any, choices: Iterable[Any] | str, *, hint: str | None = None):
        self.key, self.value = key, value
        self.choices = choices if isinstance(choices, str) else sorted(map(str, choices))
        shown = self.choices if isinstance(self.choices, str) else ", ".join(self.choices)
        super().__init__(
            f"{key}={value!r} is not valid; valid: {shown}",
            hint=hint or f"set {key} to one of: {shown}",
        )


class CheckpointError(TampOcpError):
    """A checkpoint or policy file cannot be read: missing, truncated, not a torch file, not a tamp_ocp checkpoint,
    or naming code that loading it would run (:func:`~tamp_ocp.runtime.checkpoints.load_checkpoint`)."""


class DatasetError(TampOcpError):
    """A saved dataset folder cannot be used: a file missing or changed since it was saved (its manifest's SHA-256),
    unreadable, or rows of another shape than the policy spec reads."""


class SimulationUnstable(TampOcpError):
    """The simulator's state diverged during a step: MuJoCo's bad position, velocity or acceleration warning (NaN,
    Inf or beyond 1e10). MuJoCo then resets its data to the model's home pose, so nothing after it is trustworthy; the
    learning loop abandons that problem or episode and counts it."""

    hint = "the problem or episode is abandoned; if it recurs, lower the controls' limits or the physics timestep"


class RunDirError(TampOcpError):
    """The run directory cannot be created or written, or its disk has too little space for a run's files."""

    hint = "give a writable hydra.run.dir on a disk with space left"


class CheckpointMismatch(TampOcpError):
    """A checkpoint was trained with another policy spec than the code builds now for this domain (its weights do not
    fit, or would read other inputs): a run to resume, or a policy to evaluate or start the planners from."""

    hint = "use the code and the configuration it was trained with (a model's card names both), or train a new one"


class PlanningFailed(TampOcpError):
    """The task planner found no plan (unreachable goal, time-out, or planner error)."""

    hint = "check that the goal is reachable from the initial state, or raise planner.timeout_s"

    def __init__(self, message: str, *, status: str = "unsolvable", pddl: tuple[str, str] | None = None, hint: str | None = None):
        self.status = status
        self.pddl = pddl
        super().__init__(message, hint=hint)


class InvalidPlan(TampOcpError):
    """A plan failed validation: a precondition or the goal does not hold on the symbolic states."""

    hint = "this is a planner or domain bug: export the problem with to_pddl() and inspect the failing step"

    def __init__(self, message: str, *, step: int, missing: Iterable[str] = ()):
        self.step = step
        self.missing = list(missing)
        super().__init__(message)


class OcpInfeasible(TampOcpError):
    """The trajectory optimiser could not satisfy the constraints.

    ``violations`` maps each violated constraint's name to its largest violation; ``status`` is the
    solver's own status string; ``solution`` is the last iterate (a :class:`tamp_ocp.ocp.Solution`).
    """

    hint = "relax the named constraints, lengthen the horizon, or give a better initial guess"

    def __init__(self, status: str, violations: dict[str, float], solution: Any = None):
        self.status = status
        self.violations = dict(violations)
        self.solution = solution
        worst = ", ".join(f"{k}={v:.3g}" for k, v in sorted(self.violations.items(), key=lambda kv: -kv[1])[:5])
        super().__init__(f"OCP infeasible ({status}); violated: {worst or 'none reported'}")

"""What a policy needs to know about a domain, as plain data (no simulator import): the observation size,
the task heads, which heads each action uses, and the stage-1 affine selection of each action.

A selection term ``(coef, offset, index_head, width)`` adds ``coef · obs[offset + width·choice : … + width]``
where ``choice`` is the index chosen by head ``index_head``; e.g. object i → target j in pick2d is
``grip_to_targ[j] − grip_to_obj[i]``.

Scales: the networks see ``observation / obs_scale`` and ``params / param_scale`` (inputs of order one); the
domain gives them in its units, ``None`` means 1. Controls stay in the domain's units, and so does the L2 loss:
dividing the pick2d velocities by their limits (8 m/s) in the loss made the policies less precise.

With ``param_fine_scale`` set, stage 2 also sees tanh(params / param_fine_scale): the last few decimetres of a
transfer, where placing within an object's radius is decided, are then of order one too. ``obs_fine_scale`` does
the same for observation entries (0: none) in the task policy, which decides transfer → place in those decimetres
(stage 2 did not gain from them on pick2d, offline).

Frames: with ``heading_index`` set, the observation carries the robot's heading (cos, sin) there, and the
networks predict the planar velocity (controls 0 and 1) in the robot frame; they return it rotated into the
world axes the simulator takes (an exact rotation, no weights), so datasets and losses stay in the domain's
controls. ``None`` (robosuite's joint velocities): the controls come out as predicted.

Binary controls (``binary_controls``): control entries that the planner only ever commands at −1 or 1 (pick2d's
gripper: open or closed). The networks regress them like the others (L2), and what is executed is their sign
(:func:`tamp_ocp.policy.hierarchical.executed_controls`). Otherwise a switch the network has half learnt leaves the
fingers half open, and their hooks drag the object just placed as the robot backs away.

Masked entries (``motion_masked_obs``): observation entries stage 2 does not see (set to 0 before its first
layer; the task net sees them). robosuite's last gripper command: stage 2's gripper label is the next command,
which differs from it only where it switches, so a network that sees it copies it and closes late or never; the
task net needs it, to tell an object held from one the open fingers are about to grasp.

Conditioned heads (``conditioned``): a head with one row of logits per choice of an earlier head, e.g. the
target per object (:mod:`tamp_ocp.policy.heads`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from tamp_ocp.errors import CheckpointMismatch


@dataclass(frozen=True)
class SelectionTerm:
    coef: float
    offset: int
    index_head: str
    width: int


@dataclass
class PolicySpec:
    obs_dim: int
    control_dim: int
    actions: tuple[str, ...]  # names, in the order of the "action" head
    heads: dict[str, int]  # head name -> number of choices; "action" first
    uses: dict[str, tuple[str, ...]]  # action -> parameter heads it uses
    selection: dict[str, tuple[SelectionTerm, ...]] = field(default_factory=dict)
    param_dim: int = 2
    obs_scale: tuple[float, ...] | None = None  # (obs_dim,)
    param_scale: float = 1.0
    heading_index: int | None = None  # observation index of cos(yaw), sin(yaw) following
    param_fine_scale: float | None = None  # also give stage 2 tanh(params / this): resolution near zero (m)
    obs_fine_scale: tuple[float, ...] | None = None  # (obs_dim,): also give the task net tanh(obs_i / this_i) where > 0
    conditioned: dict[str, str] = field(default_factory=dict)  # head -> earlier head it has one row of logits per choice of
    binary_controls: tuple[int, ...] = ()  # control indices executed as their sign (±1)
    motion_masked_obs: tuple[int, ...] = ()  # observation entries stage 2 sees as 0 (e.g. the last gripper command)

    @classmethod
    def from_saved(cls, saved: dict) -> "PolicySpec":
        """The spec a checkpoint stores (its ``spec`` dict); one with fields this code does not have (written by other
        code) is a :class:`~tamp_ocp.errors.CheckpointMismatch` naming them."""
        unknown = sorted(set(saved) - {f.name for f in fields(cls)})
        if unknown:
            raise CheckpointMismatch(f"the checkpoint's policy spec has fields this code does not know: {', '.join(unknown)}")
        return cls(**saved)

    def logit_sizes(self) -> list[int]:
        """Raw output size of each head: n_h, or n_h · n_cond for a head conditioned on head cond."""
        return [n * self.heads[self.conditioned[h]] if h in self.conditioned else n for h, n in self.heads.items()]

    def __post_init__(self):
        self.selection = {a: tuple(t if isinstance(t, SelectionTerm) else SelectionTerm(**t) if isinstance(t, dict) else SelectionTerm(*t) for t in terms)
                          for a, terms in self.selection.items()}
        if next(iter(self.heads)) != "action" or self.heads["action"] != len(self.actions):
            raise ValueError("heads must start with 'action', sized like actions")
        for head, cond in self.conditioned.items():
            names = list(self.heads)
            if head not in self.heads or cond not in self.heads or names.index(cond) >= names.index(head):
                raise ValueError(f"conditioned[{head!r}] = {cond!r}: both must be heads, the second before the first (heads: {names})")
        self.binary_controls = tuple(int(i) for i in self.binary_controls)
        if any(not 0 <= i < self.control_dim for i in self.binary_controls):
            raise ValueError(f"binary_controls {self.binary_controls}: indices of the controls, 0 ≤ i < control_dim = {self.control_dim}")
        self.motion_masked_obs = tuple(int(i) for i in self.motion_masked_obs)
        if any(not 0 <= i < self.obs_dim for i in self.motion_masked_obs):
            raise ValueError(f"motion_masked_obs {self.motion_masked_obs}: observation indices, 0 ≤ i < obs_dim = {self.obs_dim}")
        for name in ("obs_scale", "obs_fine_scale"):
            value = getattr(self, name)
            if value is not None and len(value) != self.obs_dim:
                raise ValueError(f"{name} has {len(value)} entries, expected obs_dim = {self.obs_dim}")

    def fine_indices(self) -> list[int]:
        """Observation entries the task net also sees at their fine scale."""
        return [i for i, s in enumerate(self.obs_fine_scale or ()) if s > 0]

    def task_input_dim(self) -> int:
        """Size of what the task net sees of one observation: every entry, then one per fine entry."""
        return self.obs_dim + len(self.fine_indices())


def spec_differences(saved: dict, current: dict) -> list[str]:
    """Names of the PolicySpec fields in which two specs (as dicts, e.g. a checkpoint's and the domain's) differ;
    a field the saved one lacks takes its default (:meth:`PolicySpec.from_saved` reads both)."""
    def plain(value):  # tuples and lists compare alike
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value

    a, b = asdict(PolicySpec.from_saved(saved)), asdict(PolicySpec.from_saved(current))
    return [f.name for f in fields(PolicySpec) if plain(a[f.name]) != plain(b[f.name])]

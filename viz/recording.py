"""What the viewer plays: a TAMP run's ``result.json`` and ``trajectory.npz`` (written by ``run.py mode=plan``,
:func:`tamp_ocp.tamp.write_run`), read and checked before anything is drawn.

Shapes: N executed configurations, A actions tried (``result.json``'s ``actions``, infeasible ones included),
H + 1 knots of the longest OCP, nq the robot's configuration size, k the domain's scene-pose size
(``domain.scene_pose``: robosuite 7n + 2, pick2d 2n)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tamp_ocp.domains import DOMAINS
from tamp_ocp.errors import TampOcpError

TRAJECTORY, RESULT = "trajectory.npz", "result.json"
ARRAYS = ("configurations", "scene", "step_action", "knots", "guesses", "iterates", "iterate_stats", "dt")


class RecordingError(TampOcpError):
    """A file the viewer cannot play: the message names the file, what is wrong and how to get a playable one."""


@dataclass
class Recording:
    """One executed TAMP run. ``configurations`` (N, nq); ``scene`` (N, k); ``step_action`` (N,) the index in
    ``actions`` of the action whose execution reached each configuration (−1: the start); ``knots`` and
    ``guesses`` (A, H + 1, nq), NaN past an action's horizon; ``iterates`` (A, I, H + 1, nq) every SQP iterate of each
    OCP and ``iterate_stats`` (A, I, 3) its (cost, violation, accepted), NaN past an OCP's own count; ``dt`` (s) per
    configuration."""

    folder: Path
    domain: str
    n_objects: int
    objects: list[str] | None
    seed: int
    success: bool
    plan: list[str]
    actions: list[dict]
    configurations: np.ndarray
    scene: np.ndarray
    step_action: np.ndarray
    knots: np.ndarray
    guesses: np.ndarray
    iterates: np.ndarray
    iterate_stats: np.ndarray
    dt: float
    summary: dict  # the whole result.json

    @property
    def n_steps(self) -> int:
        return len(self.configurations)

    def action_at(self, step: int) -> int:
        """Index in ``actions`` of the action executing at ``step`` (−1 before the first)."""
        return int(self.step_action[int(np.clip(step, 0, self.n_steps - 1))])

    def iterate_count(self, action: int) -> int:
        """How many iterates of action ``action``'s OCP were recorded."""
        return 0 if action < 0 or self.iterates.shape[1] == 0 else int(np.sum(np.isfinite(self.iterate_stats[action, :, 0])))

    def steps_of(self, action: int) -> np.ndarray:
        """The steps (indices into ``configurations``) that action ``action``'s execution reached."""
        return np.flatnonzero(self.step_action == action)


def load_recording(path: str | Path, expect_domain: str | None = None) -> Recording:
    """The run in ``path`` (a ``trajectory.npz`` or the folder holding it and its ``result.json``). Raises
    :class:`RecordingError` naming the problem: a missing or unreadable file, arrays from before the viewer
    (no scene poses), inconsistent lengths, or a domain other than ``expect_domain``."""
    path = Path(path)
    folder = path.parent if path.suffix == ".npz" else path
    npz, result = (path if path.suffix == ".npz" else folder / TRAJECTORY), folder / RESULT
    for f in (npz, result):
        if not f.is_file():
            raise RecordingError(f"{f}: no such file; the viewer plays the folder that `python run.py mode=plan "
                                 f"hydra.run.dir=DIR` writes ({TRAJECTORY} and {RESULT} together)")
    try:
        summary = json.loads(result.read_text())
    except (OSError, ValueError) as e:
        raise RecordingError(f"{result}: not readable JSON ({e}); write it again with `python run.py mode=plan`") from e
    try:
        with np.load(npz, allow_pickle=False) as z:
            missing = [k for k in ARRAYS if k not in z.files]
            if missing:
                raise RecordingError(f"{npz}: no {', '.join(missing)}: written by an older tamp_ocp; run "
                                     f"`python run.py mode=plan` again to record what the viewer draws")
            arrays = {k: z[k] for k in ARRAYS}
    except (OSError, ValueError) as e:
        raise RecordingError(f"{npz}: not a readable .npz ({e}); write it again with `python run.py mode=plan`") from e
    domain = summary.get("domain")
    if domain not in DOMAINS:
        raise RecordingError(f"{result}: domain {domain!r} is none of {DOMAINS}")
    if expect_domain is not None and domain != expect_domain:
        raise RecordingError(f"{npz}: a {domain} run, not {expect_domain}; open it without --domain or pick a {expect_domain} run")
    n, actions = len(arrays["configurations"]), summary.get("actions", [])
    if len(arrays["scene"]) != n or len(arrays["step_action"]) != n or len(arrays["knots"]) != len(actions):
        raise RecordingError(f"{npz}: {n} configurations, {len(arrays['scene'])} scene poses, {len(arrays['step_action'])} "
                             f"step labels and {len(arrays['knots'])} OCPs for {len(actions)} actions in {result}: the two "
                             f"files are not from one run")
    return Recording(folder, domain, int(summary["n_objects"]), summary.get("objects"), int(summary["seed"]), bool(summary["success"]),
                     list(summary.get("plan", [])), actions, arrays["configurations"], arrays["scene"], arrays["step_action"].astype(int),
                     arrays["knots"], arrays["guesses"], arrays["iterates"],
                     arrays["iterate_stats"], float(arrays["dt"]), summary)

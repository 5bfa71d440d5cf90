"""Executing a refined trajectory in a domain's simulator: the tracking loop both domains share."""

from __future__ import annotations

from typing import Callable

import numpy as np


class ExecutionNoise:
    """A perturbation of the executed controls (DART, Laskey et al. 2017): one Gaussian offset per knot interval,
    ``scale`` (std, in control units) on every control but ``fixed`` (the gripper), held for the interval's control
    steps. The recorded label stays the clean feedback command, so rows at perturbed states teach the correction back
    to the plan, which the expert's own executions never show.

    ``scale`` 0.3 on robosuite (joint velocities in units of 0.5 rad/s, knots of 0.15 s) moves the joints by about
    20 mrad in an interval, 1–2 cm at the grip site: the size of a learned policy's errors before a grasp."""

    def __init__(self, scale: float, n_controls: int, fixed: tuple[int, ...] = (), seed: int = 0):
        self.scale, self.rng = scale, np.random.default_rng(seed)
        self.mask = np.ones(n_controls)
        self.mask[list(fixed)] = 0.0
        self._interval, self._offset = None, np.zeros(n_controls)

    def __call__(self, u: np.ndarray, k: int) -> np.ndarray:
        if k != self._interval:
            self._interval, self._offset = k, self.scale * self.rng.standard_normal(len(self.mask)) * self.mask
        return u + self._offset


def track(domain, sim, xs: np.ndarray, control: Callable, read_state: Callable, steps_per_knot: int = 1,
          record: bool = True, action=None, noise: ExecutionNoise | None = None, on_step: Callable | None = None):
    """Track the knots ``xs`` (T + 1, nq), ``steps_per_knot`` control steps per knot interval.

    ``control(xs, state, k, s) -> u`` is the domain's feedback law for step ``s`` of interval ``k`` from the
    measured ``state``; ``read_state(record)`` reads the simulator. Returns (observations (N, d), controls
    (N, nu), executed configurations (N + 1, nq), post_held (N,) bool: whether ``action``'s post-conditions
    already held when each observation was taken; all False without ``action``), N = T · steps_per_knot.

    ``noise`` (:class:`ExecutionNoise`) perturbs what is executed but in the last knot interval, clipped to the domain's
    control limits; the controls returned are the clean commands, the labels of the rows. The last interval runs clean
    so that the feedback law brings the state back to the plan's end and the post-conditions judge the plan, not the
    perturbation (robosuite, 2 objects, scale 0.3: 7 of 25 plans perturbed to the end failed, 6 of them a moveto that
    ended 1.6–2.2 cm off the object's axis, past ``ready``'s 1.5 cm; none of 25 with the last interval clean:
    docs/results.md#robosuite-learning). ``on_step(state)``, if given, sees the
    state read before the first step and after every step (N + 1 calls, as the configurations returned)."""
    state = read_state(record)  # one read per step: robosuite's state() runs its success check
    if on_step is not None:
        on_step(state)
    obs, us, qs, held = [], [], [state.robot], []
    for k in range(len(xs) - 1):
        for s in range(steps_per_knot):
            u = control(xs, state, k, s)
            if record:
                obs.append(domain.observe_state(state))
                held.append(action is not None and not domain.failed_post(action, state))
            us.append(u)
            if noise is not None and k < len(xs) - 2:
                lim = domain.control_limits()
                sim.step(np.clip(noise(u, k), -lim, lim))
            else:
                sim.step(u)
            state = read_state(record)
            qs.append(state.robot)
            if on_step is not None:
                on_step(state)
    nu = len(domain.control_limits())
    return (np.array(obs, dtype=np.float32).reshape(-1, domain.observation_size), np.array(us).reshape(-1, nu), np.array(qs),
            np.array(held, dtype=bool))

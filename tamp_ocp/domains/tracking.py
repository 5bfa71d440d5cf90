"""Executing a refined trajectory in a domain's simulator: the tracking loop both domains share."""

from __future__ import annotations

from typing import Callable

import numpy as np


def track(domain, sim, xs: np.ndarray, control: Callable, read_state: Callable, steps_per_knot: int = 1,
          record: bool = True, action=None):
    """Track the knots ``xs`` (T + 1, nq), ``steps_per_knot`` control steps per knot interval.

    ``control(xs, state, k, s) -> u`` is the domain's feedback law for step ``s`` of interval ``k`` from the
    measured ``state``; ``read_state(record)`` reads the simulator. Returns (observations (N, d), controls
    (N, nu), executed configurations (N + 1, nq), post_held (N,) bool: whether ``action``'s post-conditions
    already held when each observation was taken; all False without ``action``), N = T · steps_per_knot."""
    state = read_state(record)  # one read per step: robosuite's state() runs its success check
    obs, us, qs, held = [], [], [state.robot], []
    for k in range(len(xs) - 1):
        for s in range(steps_per_knot):
            u = control(xs, state, k, s)
            if record:
                obs.append(domain.observe_state(state))
                held.append(action is not None and not domain.failed_post(action, state))
            us.append(u)
            sim.step(u)
            state = read_state(record)
            qs.append(state.robot)
    nu = len(domain.control_limits())
    return (np.array(obs, dtype=np.float32).reshape(-1, domain.observation_size), np.array(us).reshape(-1, nu), np.array(qs),
            np.array(held, dtype=bool))

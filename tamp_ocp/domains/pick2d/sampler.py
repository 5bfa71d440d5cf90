"""Problem distribution P_prob of pick2d: robot and objects at random, ≥ min_spacing apart, unique targets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp_ocp.domains.pick2d.layout import MAX_OBJECTS, N_TARGETS, Pick2DLayout
from tamp_ocp.errors import ConfigError


@dataclass
class Pick2DProblem:
    """Initial configuration x0 and goal: robot_q (3,) x, y, yaw; objects (n, 2); goal (n,) target indices."""

    robot_q: np.ndarray
    objects: np.ndarray
    goal: np.ndarray
    seed: int | None = None


def check_n_objects(n_objects: int) -> int:
    if not isinstance(n_objects, (int, np.integer)) or not 1 <= n_objects <= MAX_OBJECTS:
        raise ConfigError("domain.n_objects", n_objects, [str(i) for i in range(1, MAX_OBJECTS + 1)],
                          hint=f"pick2d has 1 to {MAX_OBJECTS} objects")
    return int(n_objects)


def sample_problem(n_objects: int, rng: np.random.Generator | int, layout: Pick2DLayout = Pick2DLayout()) -> Pick2DProblem:
    """Rejection-sample n objects + the robot in the start area with pairwise spacing ≥ min_spacing."""
    n = check_n_objects(n_objects)
    seed = rng if isinstance(rng, (int, np.integer)) else None
    rng = np.random.default_rng(rng)
    x0, x1, y0, y1 = layout.start_area
    for _ in range(10000):
        pts = np.column_stack([rng.uniform(x0, x1, n + 1), rng.uniform(y0, y1, n + 1)])
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(n + 1) * 1e9
        if d.min() >= layout.min_spacing:
            break
    else:  # pragma: no cover - the area fits far more than 6 points
        raise ConfigError("layout.min_spacing", layout.min_spacing, "a smaller spacing")
    goal = rng.permutation(N_TARGETS)[:n]
    return Pick2DProblem(np.array([*pts[0], rng.uniform(-np.pi, np.pi)]), pts[1:], goal, seed)

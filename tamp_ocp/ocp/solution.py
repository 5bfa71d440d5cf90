"""What a solve returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Solution:
    """A solved (or best-effort) trajectory.

    xs: (horizon + 1, nq) joint positions at the knots; us: (horizon, nq) joint velocities (units/s);
    cost: weighted total; costs: weighted value per cost name; iterations: QP (SQP) or NLP (IPOPT) iterations;
    time: wall time in s; violation: largest constraint violation; violations: per constraint name;
    status: 'converged', 'infeasible' or 'max_iterations'; worst_collision: the closest pair.
    """

    xs: np.ndarray
    us: np.ndarray
    cost: float
    iterations: int
    time: float
    violation: float
    status: str
    costs: dict[str, float] = field(default_factory=dict)
    violations: dict[str, float] = field(default_factory=dict)
    solver: str = "sqp"
    worst_collision: str = ""  # "geometry|obstacle@knot" of the smallest collision margin, if any


    @property
    def worst_obstacle(self) -> str:
        """Obstacle name of :attr:`worst_collision` ('' if none)."""
        return self.worst_collision.split("|")[1].split("@")[0] if "|" in self.worst_collision else ""

    @property
    def success(self) -> bool:
        return self.status == "converged"

"""Random PickPlace problems: the robot near robosuite's initial configuration (its Gaussian initialisation
noise, σ = 0.02 rad), the active objects at random positions and yaws in bin1, apart from each other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp_ocp.domains.robosuite.layout import BIN1_POS, BIN_SIZE, SAWYER_INIT_QPOS

HORIZONTAL_RADIUS = {"milk": 0.029, "bread": 0.032, "cereal": 0.053, "can": 0.026}  # m, from the mesh bounds


@dataclass
class RobosuiteProblem:
    """``robot_q`` (7,) rad; ``positions`` (n, 2) m and ``yaws`` (n,) rad of the active objects ``names``
    (upright on the floor of bin1); or, for a state visited during learning, ``sim_state``."""

    names: tuple[str, ...]
    robot_q: np.ndarray
    positions: np.ndarray
    yaws: np.ndarray
    seed: int | None = None
    sim_state: np.ndarray | None = None  # a whole simulator state (RobosuiteSim.full_state) instead of the above


def sample_problem(names: tuple[str, ...], rng, margin: float = 0.03, gap: float = 0.04, noise: float = 0.02) -> RobosuiteProblem:
    """Objects inside bin1 at least ``margin`` from its walls and ``gap`` apart (bounding circles)."""
    seed = int(rng) if isinstance(rng, (int, np.integer)) else None
    rng = np.random.default_rng(rng)
    inner = BIN_SIZE[:2] / 2 - 0.01  # the walls are 2 cm thick boxes centred on the bin's edge
    for _ in range(1000):
        pos, ok = [], True
        for n in names:
            half = inner - HORIZONTAL_RADIUS[n] - margin
            p = BIN1_POS[:2] + rng.uniform(-half, half)
            if any(np.linalg.norm(p - q) < HORIZONTAL_RADIUS[n] + HORIZONTAL_RADIUS[m] + gap for q, m in zip(pos, names)):
                ok = False
                break
            pos.append(p)
        if ok:
            q = SAWYER_INIT_QPOS + noise * rng.standard_normal(7)
            return RobosuiteProblem(tuple(names), q, np.array(pos), rng.uniform(-np.pi, np.pi, len(names)), seed)
    raise RuntimeError("could not place the objects apart in bin1")  # not reached for up to 4 objects

"""Fixed layout of the pick2d world (the authors' 2D pick-place): 8 targets, the object area, the robot.

Units: metres. Objects and the robot start in x ∈ [−7, 7), y ∈ [−8, −2), at least ``min_spacing`` apart; each
object has a unique target among the 8 at y = 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp_ocp.robot import PlanarGripperParams

TARGETS = np.array([(x, 2.0) for x in (-6.4, -4.6, -2.8, -1.0, 1.0, 2.8, 4.6, 6.4)])
N_TARGETS = len(TARGETS)
MAX_OBJECTS = 5


@dataclass(frozen=True)
class Pick2DLayout:
    object_radius: float = 0.3
    start_area: tuple[float, float, float, float] = (-7.0, 7.0, -8.0, -2.0)
    min_spacing: float = 2.0
    robot: PlanarGripperParams = PlanarGripperParams()
    wall_thickness: float = 0.2

    @property
    def targets(self) -> np.ndarray:
        return TARGETS

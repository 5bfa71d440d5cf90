"""RobotModel / RobotData: the Pinocchio Model/Data split, with a coal collision GeometryModel.

A :class:`RobotModel` is constant (kinematic tree, frames, collision shapes); :func:`RobotModel.create_data`
gives the mutable workspace every algorithm writes into. Units: metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin


@dataclass
class RobotModel:
    """Kinematic model (``pin.Model``) plus its collision geometry (``pin.GeometryModel``).

    ``lower``/``upper`` (nq,) are position limits, ``velocity_limit`` (nv,) in units per second.
    """

    model: pin.Model
    geometry: pin.GeometryModel
    name: str = "robot"
    lower: np.ndarray = field(default=None)  # type: ignore[assignment]
    upper: np.ndarray = field(default=None)  # type: ignore[assignment]
    velocity_limit: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        if self.lower is None:
            self.lower = np.asarray(self.model.lowerPositionLimit, dtype=float).copy()
        if self.upper is None:
            self.upper = np.asarray(self.model.upperPositionLimit, dtype=float).copy()
        if self.velocity_limit is None:
            self.velocity_limit = np.asarray(self.model.velocityLimit, dtype=float).copy()

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def geometry_names(self) -> list[str]:
        return [g.name for g in self.geometry.geometryObjects]

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            from tamp_ocp.errors import ConfigError

            raise ConfigError("frame", name, [f.name for f in self.model.frames])
        return self.model.getFrameId(name)

    def create_data(self) -> "RobotData":
        return RobotData(self.model.createData(), self.geometry.createData())

    def with_attached(self, name: str, shape: coal.CollisionGeometry, frame: str, placement: pin.SE3) -> "RobotModel":
        """A copy whose geometry also carries ``shape`` rigidly attached to ``frame`` at ``placement``.

        Used for a held object: it then collides with the scene as part of the robot.
        """
        fid = self.frame_id(name=frame)
        f = self.model.frames[fid]
        geometry = self.geometry.copy()
        geometry.addGeometryObject(pin.GeometryObject(name, f.parentJoint, fid, f.placement * placement, shape))
        return RobotModel(self.model, geometry, self.name, self.lower, self.upper, self.velocity_limit)


@dataclass
class RobotData:
    """Mutable workspace of a :class:`RobotModel`: ``pin.Data`` and ``pin.GeometryData``."""

    data: pin.Data
    geometry: pin.GeometryData

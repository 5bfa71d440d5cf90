"""Signed distances between robot geometry and a static scene, with witness points and normals (coal).

A :class:`Scene` is a set of named static obstacles. :func:`robot_scene_distances` returns one
:class:`Witness` per (robot geometry, obstacle) pair within ``max_distance``; :func:`distance_gradient`
linearises a witness through the Pinocchio Jacobian: d(q + dq) ≈ d + ∇d · dq with ∇d = −nᵀ J(p_robot),
where n is the unit normal from the robot's witness point towards the obstacle's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from tamp_ocp.robot.kinematics import point_jacobian
from tamp_ocp.robot.model import RobotData, RobotModel


def _bounding_radius(shape: coal.CollisionGeometry) -> float:
    shape.computeLocalAABB()
    return float(shape.aabb_radius) + float(np.linalg.norm(shape.aabb_center))


@dataclass
class Obstacle:
    """A static collision shape placed in the world (metres)."""

    name: str
    shape: coal.CollisionGeometry
    placement: pin.SE3

    def __post_init__(self):
        self.radius = _bounding_radius(self.shape)
        self.transform = coal.Transform3s(self.placement.rotation, self.placement.translation)


@dataclass
class Scene:
    """Named static obstacles (walls, tables, objects not held)."""

    obstacles: list[Obstacle] = field(default_factory=list)

    def add(self, name: str, shape: coal.CollisionGeometry, placement: pin.SE3) -> None:
        self.obstacles.append(Obstacle(name, shape, placement))

    def without(self, *names: str) -> "Scene":
        return Scene([o for o in self.obstacles if o.name not in names])

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.obstacles]


@dataclass
class Witness:
    """Result of one distance query: signed ``distance`` (m, negative in penetration), witness points on the
    robot and the obstacle (world, m), unit ``normal`` from robot to obstacle, and who took part."""

    geometry: str
    geometry_index: int
    obstacle: str
    distance: float
    point_robot: np.ndarray
    point_obstacle: np.ndarray
    normal: np.ndarray


_REQUEST = coal.DistanceRequest()
_REQUEST.enable_signed_distance = True
_REQUEST.gjk_tolerance = 1e-9  # curved shapes: GJK converges to its tolerance, gradients need better
_REQUEST.epa_tolerance = 1e-9


def pair_distance(shape_a, tf_a: coal.Transform3s, shape_b, tf_b: coal.Transform3s):
    """Signed distance, witness points and unit normal (a → b) between two placed coal shapes."""
    res = coal.DistanceResult()
    d = coal.distance(shape_a, tf_a, shape_b, tf_b, _REQUEST, res)
    p1, p2 = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
    n = np.array(res.normal)
    norm = np.linalg.norm(n)
    if norm < 1e-12:  # coincident witness points: fall back on the centre-to-centre direction
        n = tf_b.getTranslation() - tf_a.getTranslation()
        norm = np.linalg.norm(n) or 1.0
    return d, p1, p2, n / norm


def robot_scene_distances(
    robot: RobotModel, data: RobotData, scene: Scene, max_distance: float = np.inf
) -> list[Witness]:
    """Distances of every robot geometry to every obstacle closer than ``max_distance`` (bounding-sphere
    broad phase first). Call :func:`tamp_ocp.robot.forward_kinematics` before."""
    out: list[Witness] = []
    for gi, g in enumerate(robot.geometry.geometryObjects):
        M = data.geometry.oMg[gi]
        centre = M.translation
        rg = getattr(g, "_tamp_radius", None)
        if rg is None:
            rg = _bounding_radius(g.geometry)
            g._tamp_radius = rg  # cache on the (constant) geometry object
        tf = coal.Transform3s(M.rotation, centre)
        for ob in scene.obstacles:
            if np.linalg.norm(ob.placement.translation - centre) - rg - ob.radius > max_distance:
                continue
            d, p1, p2, n = pair_distance(g.geometry, tf, ob.shape, ob.transform)
            if d <= max_distance:
                out.append(Witness(g.name, gi, ob.name, d, p1, p2, n))
    return out


def distance_gradient(robot: RobotModel, data: RobotData, witness: Witness) -> np.ndarray:
    """(nv,) gradient of the signed distance w.r.t. q at the current configuration."""
    joint = robot.geometry.geometryObjects[witness.geometry_index].parentJoint
    return -witness.normal @ point_jacobian(robot, data, joint, witness.point_robot)

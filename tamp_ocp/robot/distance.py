"""Signed distances between robot geometry and a static scene, with witness points and normals (coal).

A :class:`Scene` is a set of named static obstacles. :func:`robot_scene_distances` returns one
:class:`Witness` per (robot geometry, obstacle) pair within ``max_distance``: a vectorised broad phase (the
robot geometry's bounding sphere against each obstacle's bounding sphere and world AABB) leaves coal only the
pairs that can be that close; :func:`distance_gradient`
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


def _local_box(shape: coal.CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), half extents (3,)) of the shape's local AABB (m); call :func:`_bounding_radius` before."""
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


@dataclass
class Obstacle:
    """A static collision shape placed in the world (metres)."""

    name: str
    shape: coal.CollisionGeometry
    placement: pin.SE3

    def __post_init__(self):
        self.radius = _bounding_radius(self.shape)
        self.transform = coal.Transform3s(self.placement.rotation, self.placement.translation)
        centre, half = _local_box(self.shape)
        R = self.placement.rotation
        centre, half = R @ centre + self.placement.translation, np.abs(R) @ half  # as broad_phase places the robot's
        self.aabb_min, self.aabb_max = centre - half, centre + half  # (3,) world AABB (m)


@dataclass
class Scene:
    """Named static obstacles (walls, tables, objects not held)."""

    obstacles: list[Obstacle] = field(default_factory=list)

    def add(self, name: str, shape: coal.CollisionGeometry, placement: pin.SE3) -> None:
        self.obstacles.append(Obstacle(name, shape, placement))

    def broad_phase_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(centres (N, 3), bounding radii (N,), world AABB min (N, 3), max (N, 3)) of the obstacles, cached
        until the number of obstacles changes (obstacles are static: only added)."""
        cached = self.__dict__.get("_bounds")
        if cached is None or len(cached[1]) != len(self.obstacles):
            obs = self.obstacles
            cached = (np.array([o.placement.translation for o in obs]).reshape(-1, 3), np.array([o.radius for o in obs]),
                      np.array([o.aabb_min for o in obs]).reshape(-1, 3), np.array([o.aabb_max for o in obs]).reshape(-1, 3))
            self.__dict__["_bounds"] = cached
        return cached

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


def geometry_bounds(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(radii (G,), local AABB centres (G, 3), half extents (G, 3)) of the robot's geometries, each in its own
    frame (m); cached on ``robot`` (a model's geometry does not change: :meth:`RobotModel.with_attached` makes a
    new model)."""
    bounds = robot.__dict__.get("_geometry_bounds")
    if bounds is None:
        shapes = [g.geometry for g in robot.geometry.geometryObjects]
        radii = np.array([_bounding_radius(s) for s in shapes])  # also computes each local AABB
        boxes = [_local_box(s) for s in shapes]
        bounds = (radii, np.array([c for c, _ in boxes]).reshape(-1, 3), np.array([h for _, h in boxes]).reshape(-1, 3))
        robot.__dict__["_geometry_bounds"] = bounds
    return bounds


def geometry_placements(data: RobotData) -> tuple[np.ndarray, np.ndarray]:
    """(rotations (G, 3, 3), translations (G, 3), m) of the robot's geometries in the world, as the last
    :func:`tamp_ocp.robot.forward_kinematics` left them."""
    placements = data.geometry.oMg
    return (np.array([placements[i].rotation for i in range(len(placements))]),
            np.array([placements[i].translation for i in range(len(placements))]))


def broad_phase(robot: RobotModel, scene: Scene, rotations: np.ndarray, translations: np.ndarray,
                max_distance: float) -> np.ndarray:
    """(..., G, N) bool: the (robot geometry, obstacle) pairs that may be within ``max_distance`` (m) with the
    geometries placed at ``rotations`` (..., G, 3, 3) and ``translations`` (..., G, 3) (e.g. one row per
    configuration of a trajectory).

    A pair is ruled out when a lower bound of its distance exceeds ``max_distance``: the gap between the two
    bounding spheres or between the two world AABBs, whichever is larger. Both bounds hold for penetrating pairs
    too, so no pair within reach is lost."""
    centres, radii, lo, hi = scene.broad_phase_bounds()
    robot_radii, box_centres, box_halves = geometry_bounds(robot)
    c = (np.einsum("...gij,gj->...gi", rotations, box_centres) + translations)[..., None, :]  # geometry AABBs:
    half = np.einsum("...gij,gj->...gi", np.abs(rotations), box_halves)[..., None, :]  # centres, half extents
    sphere_gap = np.sqrt(((centres - translations[..., None, :]) ** 2).sum(axis=-1)) - radii - robot_radii[:, None]
    box_gap = np.sqrt((np.maximum(np.maximum(lo - (c + half), (c - half) - hi), 0.0) ** 2).sum(axis=-1))
    return np.maximum(sphere_gap, box_gap) <= max_distance


def robot_scene_distances(
    robot: RobotModel, data: RobotData, scene: Scene, max_distance: float = np.inf, candidates: np.ndarray | None = None
) -> list[Witness]:
    """Distances of every robot geometry to every obstacle closer than ``max_distance``. Call
    :func:`tamp_ocp.robot.forward_kinematics` before. ``candidates`` (G, N): the pairs to ask coal about, from
    :func:`broad_phase` at this configuration (computed here if None)."""
    out: list[Witness] = []
    if not scene.obstacles:
        return out
    if candidates is None:
        candidates = broad_phase(robot, scene, *geometry_placements(data), max_distance)
    placements, objects, tf, last = data.geometry.oMg, robot.geometry.geometryObjects, None, -1
    for gi, oi in zip(*(idx.tolist() for idx in np.nonzero(candidates))):
        if gi != last:
            M = placements[gi]
            g, tf, last = objects[gi], coal.Transform3s(M.rotation, M.translation), gi
        ob = scene.obstacles[oi]
        d, p1, p2, n = pair_distance(g.geometry, tf, ob.shape, ob.transform)
        if d <= max_distance:
            out.append(Witness(g.name, gi, ob.name, d, p1, p2, n))
    return out


def distance_gradient(robot: RobotModel, data: RobotData, witness: Witness) -> np.ndarray:
    """(nv,) gradient of the signed distance w.r.t. q at the current configuration."""
    joint = robot.geometry.geometryObjects[witness.geometry_index].parentJoint
    return -witness.normal @ point_jacobian(robot, data, joint, witness.point_robot)

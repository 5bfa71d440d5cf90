"""The two domains drawn in a viser scene from the project's own models, posed per step of a :class:`Recording`.

- robosuite: the Sawyer's visual meshes (robosuite's ``robot.xml`` through Pinocchio, VISUAL geometry) and, on a
  toggle, the coal collision primitives of :func:`~tamp_ocp.robot.build_sawyer_robot`, both posed by Pinocchio's
  forward kinematics; the gripper's base and fingers (the fingers at their recorded slide positions); the bins'
  collision boxes and the objects' collision primitives as robosuite's model gives them.
- pick2d: the planar robot (body, heading, fingers at the recorded half-opening), the walls, the 8 targets
  (each object's own target ringed in its colour) and the objects.

A scene's ``pose(step)`` moves what moves; ``grip_path(xs)`` gives the grip site's world positions (m) along
knots ``xs`` (H + 1, nq), for drawing an OCP solution or the guess it started from. Units: metres, radians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import trimesh

from viz.recording import Recording

OBJECT_COLOURS = [(230, 50, 50), (230, 150, 25), (150, 50, 200), (25, 180, 200), (200, 200, 25)]


def _wxyz(R: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(np.asarray(R, float))
    return np.array([q.w, q.x, q.y, q.z])


def _primitive(geometry) -> trimesh.Trimesh | None:
    """A triangle mesh (in the shape's own frame) of a coal primitive, or None for another kind."""
    import coal

    if isinstance(geometry, coal.Box):
        return trimesh.creation.box(extents=2 * np.asarray(geometry.halfSide))
    if isinstance(geometry, coal.Sphere):
        return trimesh.creation.icosphere(subdivisions=2, radius=geometry.radius)
    if isinstance(geometry, coal.Capsule):
        return trimesh.creation.capsule(height=2 * geometry.halfLength, radius=geometry.radius)
    if isinstance(geometry, coal.Cylinder):
        return trimesh.creation.cylinder(radius=geometry.radius, height=2 * geometry.halfLength)
    return None


def _add_mesh(server, name: str, mesh: trimesh.Trimesh, colour, opacity: float | None = None, visible: bool = True):
    return server.scene.add_mesh_simple(name, np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32), color=colour,
                                        opacity=opacity, visible=visible)


class RobosuiteScene:
    """PickPlace with the Sawyer; ``rec.scene`` rows are (position, quaternion (w, x, y, z)) per active object,
    then the two finger slides (m)."""

    OPEN_SLIDE = 0.020833  # m: each finger's slide when open (RobosuiteSim.reset)

    def __init__(self, server, rec: Recording):
        from tamp_ocp.domains import make_domain
        from tamp_ocp.domains.robosuite.layout import BIN1_POS, BIN2_POS, BIN_SIZE
        from tamp_ocp.domains.robosuite.sim import RobosuiteSim
        from tamp_ocp.robot.sawyer import FINGER_BOX, FINGER_Y, FINGER_Z, PICKPLACE_BASE, sawyer_visual_geometry

        self.server, self.rec = server, rec
        domain = make_domain("robosuite", objects=rec.objects)
        self.robot, self.names = domain.robot, domain.names
        sim = RobosuiteSim(self.names)  # the bins' boxes and the objects' primitives, as MuJoCo has them
        self.shapes, bins = sim.shapes, sim.bin_boxes()
        sim.close()
        model = self.robot.model
        self.data = model.createData()
        self.grip = model.getFrameId("grip_site")
        self.hand = model.getFrameId("right_hand")
        self.finger_y, self.finger_z = FINGER_Y, FINGER_Z

        server.scene.add_grid("/floor", width=3.0, height=3.0, position=(0.0, 0.0, 0.0))
        for name, size, pos, rot in bins:
            server.scene.add_box(f"/bins/{name}", color=(150, 110, 70), dimensions=tuple(size), position=pos, wxyz=_wxyz(rot))
        for name, centre in (("bin1", BIN1_POS), ("bin2", BIN2_POS)):  # the tables under the bins, and the robot's pedestal
            top = centre[2] - 0.01
            server.scene.add_box(f"/tables/{name}", color=(200, 200, 200), dimensions=(BIN_SIZE[0], BIN_SIZE[1], top),
                                 position=(centre[0], centre[1], top / 2))
        base = PICKPLACE_BASE.translation
        _add_mesh(server, "/pedestal", trimesh.creation.cylinder(radius=0.12, height=base[2]), (60, 60, 60)).position = (base[0], base[1], base[2] / 2)
        self.visual = sawyer_visual_geometry()
        self.visual_data = pin.GeometryData(self.visual)
        self.meshes = {}
        for i, g in enumerate(self.visual.geometryObjects):
            if not g.meshPath or not g.meshPath.endswith((".obj", ".stl", ".dae")):
                continue  # primitives listed among the visual geoms: drawn with the collision layer
            mesh = trimesh.load(g.meshPath, force="mesh")
            mesh.apply_scale(np.asarray(g.meshScale))
            colour = tuple(int(255 * c) for c in np.asarray(g.meshColor)[:3])
            self.meshes[i] = _add_mesh(server, f"/sawyer/visual/{g.name}", mesh, colour)
        self.collision_data = pin.GeometryData(self.robot.geometry)
        self.collisions = {}
        for i, g in enumerate(self.robot.geometry.geometryObjects):
            mesh = _primitive(g.geometry)
            if mesh is not None and g.name == "gripper_base_col":  # robot.xml has no gripper: its base is drawn as planned
                self.collisions[i] = _add_mesh(server, "/sawyer/gripper_base", mesh, (60, 60, 60))
            elif mesh is not None and "finger" not in g.name:
                self.collisions[i] = _add_mesh(server, f"/sawyer/collision/{g.name}", mesh, (240, 90, 60), opacity=0.5, visible=False)
        finger = trimesh.creation.box(extents=FINGER_BOX)
        self.fingers = [_add_mesh(server, f"/sawyer/finger_{s}", finger, (60, 60, 60)) for s in ("l", "r")]
        self.objects = []
        for i, sh in enumerate(self.shapes):
            mesh = (trimesh.creation.box(extents=2 * sh.half) if sh.kind == "box"
                    else trimesh.creation.cylinder(radius=sh.half[0], height=2 * sh.half[2]))
            self.objects.append(_add_mesh(server, f"/objects/{sh.name}", mesh, OBJECT_COLOURS[i % len(OBJECT_COLOURS)]))

    def show_collisions(self, on: bool) -> None:
        for h in self.collisions.values():
            if "/collision/" in h.name:
                h.visible = on

    def grip_pose(self, q: np.ndarray) -> pin.SE3:
        """The grip site in the world at configuration ``q`` (nq,), by Pinocchio's forward kinematics."""
        pin.framesForwardKinematics(self.robot.model, self.data, np.asarray(q, float))
        return pin.SE3(self.data.oMf[self.grip])  # a copy: the data's own is overwritten by the next call

    def grip_path(self, xs: np.ndarray) -> np.ndarray:
        xs = xs[np.all(np.isfinite(xs), axis=1)]
        return np.array([self.grip_pose(q).translation for q in xs]).reshape(-1, 3)

    def pose(self, step: int) -> None:
        q, s = self.rec.configurations[step], self.rec.scene[step]
        model = self.robot.model
        pin.framesForwardKinematics(model, self.data, np.asarray(q, float))
        pin.updateGeometryPlacements(model, self.data, self.visual, self.visual_data)
        pin.updateGeometryPlacements(model, self.data, self.robot.geometry, self.collision_data)
        for i, h in self.meshes.items():
            h.position, h.wxyz = self.visual_data.oMg[i].translation, _wxyz(self.visual_data.oMg[i].rotation)
        for i, h in self.collisions.items():
            h.position, h.wxyz = self.collision_data.oMg[i].translation, _wxyz(self.collision_data.oMg[i].rotation)
        hand = self.data.oMf[self.hand]
        n = len(self.names)
        slides = s[7 * n: 7 * n + 2]
        for h, y in zip(self.fingers, (self.finger_y + slides[0] - self.OPEN_SLIDE, -self.finger_y + slides[1] + self.OPEN_SLIDE)):
            h.position, h.wxyz = hand.act(np.array([0.0, y, self.finger_z])), _wxyz(hand.rotation)
        for i, (h, sh) in enumerate(zip(self.objects, self.shapes)):
            pos, quat = s[7 * i: 7 * i + 3], s[7 * i + 3: 7 * i + 7]
            R = pin.Quaternion(*quat).normalized().toRotationMatrix()
            h.position, h.wxyz = pos + R @ sh.pos_in_body, _wxyz(R @ sh.rot_in_body)


class Pick2DScene:
    """The 2D pick-place world at height 0 … 0.4 m; ``rec.scene`` rows are each object's (x, y)."""

    HEIGHT = 0.2  # m: the centre plane of the robot and the objects (the MJCF's body height)

    def __init__(self, server, rec: Recording):
        from tamp_ocp.domains import make_domain
        from tamp_ocp.domains.pick2d.layout import TARGETS

        self.server, self.rec = server, rec
        domain = make_domain("pick2d", n_objects=rec.n_objects)
        L, p = domain.layout, domain.layout.robot
        self.p = p
        x0, x1, y0, y1 = p.workspace
        cx, cy, t = 0.5 * (x0 + x1), 0.5 * (y0 + y1), L.wall_thickness
        server.scene.add_grid("/floor", width=x1 - x0, height=y1 - y0, position=(cx, cy, 0.0), cell_size=1.0)
        for name, pos, half in (("left", (x0 - t, cy), (t, 0.5 * (y1 - y0) + 2 * t)), ("right", (x1 + t, cy), (t, 0.5 * (y1 - y0) + 2 * t)),
                                ("bottom", (cx, y0 - t), (0.5 * (x1 - x0) + 2 * t, t)), ("top", (cx, y1 + t), (0.5 * (x1 - x0) + 2 * t, t))):
            server.scene.add_box(f"/walls/{name}", color=(100, 100, 115), dimensions=(2 * half[0], 2 * half[1], 0.4), position=(*pos, 0.2))
        target_disc = trimesh.creation.cylinder(radius=L.object_radius, height=0.01)
        goals = np.asarray(rec.summary.get("target_positions", np.zeros((0, 2))), float).reshape(-1, 2)  # each object's target
        for j, (tx, ty) in enumerate(TARGETS):
            owner = [i for i, g in enumerate(goals) if np.allclose(g, (tx, ty))]
            colour = OBJECT_COLOURS[owner[0] % len(OBJECT_COLOURS)] if owner else (60, 180, 60)
            h = _add_mesh(self.server, f"/targets/{j}", target_disc, colour, opacity=0.5)
            h.position = (tx, ty, 0.005)
        body = trimesh.creation.cylinder(radius=p.body_radius, height=p.height)
        self.robot = server.scene.add_frame("/robot", show_axes=False)
        _add_mesh(server, "/robot/body", body, (50, 75, 200))
        heading = server.scene.add_box("/robot/heading", color=(255, 255, 255), dimensions=(0.24, 0.08, 0.02))
        heading.position = (0.25, 0.0, p.height / 2 + 0.01)
        self.bars = [server.scene.add_box(f"/robot/finger_{s}", color=(75, 75, 75), dimensions=(p.finger_length, p.finger_width, p.height))
                     for s in ("left", "right")]
        self.tips = [server.scene.add_box(f"/robot/tip_{s}", color=(75, 75, 75), dimensions=(p.tip_length, p.tip_depth, p.height))
                     for s in ("left", "right")]
        disc = trimesh.creation.cylinder(radius=L.object_radius, height=p.height)
        self.objects = [_add_mesh(server, f"/objects/obj{i}", disc, OBJECT_COLOURS[i % len(OBJECT_COLOURS)]) for i in range(rec.n_objects)]

    def show_collisions(self, on: bool) -> None:
        """pick2d draws its collision geometry already."""

    def grip_path(self, xs: np.ndarray) -> np.ndarray:
        xs = xs[np.all(np.isfinite(xs), axis=1)]
        g = self.p.grip_offset
        return np.column_stack([xs[:, 0] + g * np.cos(xs[:, 2]), xs[:, 1] + g * np.sin(xs[:, 2]), np.full(len(xs), self.p.height + 0.05)])

    def pose(self, step: int) -> None:
        x, y, yaw, d = self.rec.configurations[step][:4]
        p = self.p
        self.robot.position, self.robot.wxyz = (x, y, self.HEIGHT), (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        for h, t, s in zip(self.bars, self.tips, (1.0, -1.0)):
            h.position = (p.finger_centre, s * (d + 0.5 * p.finger_width), 0.0)
            t.position = (p.finger_end - 0.5 * p.tip_length, s * (d - 0.5 * p.tip_depth), 0.0)
        for i, h in enumerate(self.objects):
            h.position = (*self.rec.scene[step][2 * i: 2 * i + 2], self.HEIGHT)


def make_scene(server, rec: Recording):
    return RobosuiteScene(server, rec) if rec.domain == "robosuite" else Pick2DScene(server, rec)

"""Static landscape bodies built from a :class:`~world.worldfile.WorldSpec`.

Ground: a 1 km x 1 km static box with its top at z = 0 (a box rather than a plane: Bullet
gives a box foot four contact points on a box, two on a plane), with pybullet_data's
checker visual if present. Ramps are convex wedges rising from ``base_z`` at their low
edge, plateaus and cliffs boxes from z = -0.05 m up to their ``height``, walls boxes
standing on z = 0. Substances have no collision shape: they are
thin coloured visuals; their friction (a factor on the feet's friction) and drag (N s/m
on the body) are applied by the simulation per foot / per body. All terrain bodies are in
collision group :data:`TERRAIN_GROUP`, so rays with that mask see terrain only. Food
items (:func:`food_marker`) are visual-only bodies too: a disc of the eating radius with
a small ball on it, moved by the simulation when an item is eaten or comes back.
"""

from __future__ import annotations

import math
import os

import pybullet as p

from .worldfile import Plateau, Ramp, WorldSpec

TERRAIN_GROUP = 1
ROBOT_GROUP = 2
_SINK = 0.05   # m that boxes and wedges reach below their base


def _yaw_quat(yaw_deg: float):
    return p.getQuaternionFromEuler([0.0, 0.0, math.radians(yaw_deg)])


def _local(cx: float, cy: float, yaw_deg: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    dx, dy = x - cx, y - cy
    return c * dx + s * dy, -s * dx + c * dy


def _box_face_mesh(vertices):
    """Triangles (with flat normals) of a hexahedron given by 8 vertices: bottom 0-3, top 4-7."""
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    verts, normals, idx = [], [], []
    cx = sum(v[0] for v in vertices) / 8
    cy = sum(v[1] for v in vertices) / 8
    cz = sum(v[2] for v in vertices) / 8
    for q in quads:
        a, b, c = (vertices[i] for i in q[:3])
        u = [b[k] - a[k] for k in range(3)]
        w = [c[k] - a[k] for k in range(3)]
        n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
        ln = math.sqrt(sum(x * x for x in n)) or 1.0
        n = [x / ln for x in n]
        fc = [sum(vertices[i][k] for i in q) / 4 for k in range(3)]
        outward = (fc[0] - cx) * n[0] + (fc[1] - cy) * n[1] + (fc[2] - cz) * n[2] >= 0
        order = q if outward else tuple(reversed(q))
        if not outward:
            n = [-x for x in n]
        base = len(verts)
        for i in order:
            verts.append(list(vertices[i]))
            normals.append(n)
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return verts, normals, idx


class Terrain:
    """The static bodies of a world in one PyBullet client, plus analytic surface height."""

    def __init__(self, client: int, spec: WorldSpec):
        self.client = client
        self.spec = spec
        self.ground_id: int | None = None
        self.wall_ids: set[int] = set()
        self.body_ids: list[int] = []
        if spec.ground.enabled:
            self._build_ground()
        for r in spec.ramps:
            self._build_ramp(r)
        for pl in spec.plateaus + spec.cliffs:
            self._build_box(pl.center, pl.size[0], pl.size[1], pl.height + _SINK,
                            pl.height / 2 - _SINK / 2, pl.yaw_deg, pl.friction,
                            (0.6, 0.55, 0.45, 1.0))
        for w in spec.walls:
            wid = self._build_box(w.center, w.length, w.thickness, w.height, w.height / 2,
                                  w.yaw_deg, w.friction, (0.7, 0.3, 0.25, 1.0))
            self.wall_ids.add(wid)
        for s in spec.substances:
            z = self.height_at(*s.center)
            z = 0.0 if z is None else z
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[s.size[0] / 2, s.size[1] / 2, 0.001],
                                      rgbaColor=list(s.colour) + [1.0], physicsClientId=client)
            p.createMultiBody(0, -1, vis, [s.center[0], s.center[1], z + 0.0015],
                              _yaw_quat(s.yaw_deg), physicsClientId=client)

    # -- building
    def _finish(self, body: int, friction: float) -> int:
        p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=self.client)
        p.setCollisionFilterGroupMask(body, -1, TERRAIN_GROUP, -1, physicsClientId=self.client)
        self.body_ids.append(body)
        return body

    def _build_ground(self) -> None:
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[500, 500, 5],
                                     collisionFramePosition=[0, 0, -5], physicsClientId=self.client)
        vis = -1
        try:
            import pybullet_data
            mesh = os.path.join(pybullet_data.getDataPath(), "plane100.obj")
            if os.path.exists(mesh):
                vis = p.createVisualShape(p.GEOM_MESH, fileName=mesh, physicsClientId=self.client)
        except ImportError:  # pragma: no cover - pybullet ships pybullet_data
            pass
        if vis < 0:
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[50, 50, 0.001],
                                      rgbaColor=[0.8, 0.8, 0.8, 1], physicsClientId=self.client)
        self.ground_id = self._finish(
            p.createMultiBody(0, col, vis, [0, 0, 0], physicsClientId=self.client),
            self.spec.ground.friction)

    def _build_box(self, center, lx, ly, lz, cz, yaw_deg, friction, rgba) -> int:
        he = [lx / 2, ly / 2, lz / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=self.client)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=he, rgbaColor=list(rgba),
                                  physicsClientId=self.client)
        body = p.createMultiBody(0, col, vis, [center[0], center[1], cz], _yaw_quat(yaw_deg),
                                 physicsClientId=self.client)
        return self._finish(body, friction)

    def _build_ramp(self, r: Ramp) -> None:
        hl, hw = r.length / 2, r.width / 2
        z0, z1, zb = r.base_z, r.base_z + r.rise, r.base_z - _SINK
        v = [(-hl, -hw, zb), (hl, -hw, zb), (hl, hw, zb), (-hl, hw, zb),
             (-hl, -hw, z0), (hl, -hw, z1), (hl, hw, z1), (-hl, hw, z0)]
        col = p.createCollisionShape(p.GEOM_MESH, vertices=[list(x) for x in v],
                                     physicsClientId=self.client)
        verts, normals, idx = _box_face_mesh(v)
        vis = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, normals=normals,
                                  rgbaColor=[0.55, 0.6, 0.45, 1.0], physicsClientId=self.client)
        body = p.createMultiBody(0, col, vis, [r.center[0], r.center[1], 0.0], _yaw_quat(r.yaw_deg),
                                 physicsClientId=self.client)
        self._finish(body, r.friction)

    # -- queries
    def blocked(self, x: float, y: float, margin: float) -> bool:
        """True if (x, y) is over no terrain or within ``margin`` (m) of the footprint of a
        wall or of raised terrain (a cliff's mesa, a plateau, a ramp): where a random food
        item must not come back (approached from the side, raised terrain is a face the feet
        cannot climb)."""
        if self.height_at(x, y) is None:
            return True
        for w in self.spec.walls:
            u, v = _local(w.center[0], w.center[1], w.yaw_deg, x, y)
            if abs(u) <= w.length / 2 + margin and abs(v) <= w.thickness / 2 + margin:
                return True
        for pl in self.spec.cliffs + self.spec.plateaus:
            u, v = _local(pl.center[0], pl.center[1], pl.yaw_deg, x, y)
            if abs(u) <= pl.size[0] / 2 + margin and abs(v) <= pl.size[1] / 2 + margin:
                return True
        for r in self.spec.ramps:
            u, v = _local(r.center[0], r.center[1], r.yaw_deg, x, y)
            if abs(u) <= r.length / 2 + margin and abs(v) <= r.width / 2 + margin:
                return True
        return False

    def height_at(self, x: float, y: float) -> float | None:
        """Top surface z at (x, y) (m): the highest terrain piece there; None over a void."""
        best = 0.0 if self.spec.ground.enabled else None
        for r in self.spec.ramps:
            u, v = _local(r.center[0], r.center[1], r.yaw_deg, x, y)
            if abs(u) <= r.length / 2 and abs(v) <= r.width / 2:
                z = r.base_z + (u + r.length / 2) * math.tan(math.radians(r.slope_deg))
                best = z if best is None else max(best, z)
        pl: Plateau
        for pl in self.spec.plateaus + self.spec.cliffs:
            u, v = _local(pl.center[0], pl.center[1], pl.yaw_deg, x, y)
            if abs(u) <= pl.size[0] / 2 and abs(v) <= pl.size[1] / 2:
                best = pl.height if best is None else max(best, pl.height)
        return best


FOOD_HIDDEN_Z = -50.0   # m: where the marker of an eaten item waits (out of every picture)


def food_marker(client: int, radius: float, colour) -> int:
    """A visual-only body (no collision shape) marking one food item: a 4 mm disc of the
    eating ``radius`` and a 3 cm ball 4 cm above it; its origin is on the disc's bottom.
    Created hidden (at :data:`FOOD_HIDDEN_Z`); place it with :func:`place_food_marker`."""
    rgba = list(colour) + [1.0]
    vis = p.createVisualShapeArray(
        shapeTypes=[p.GEOM_CYLINDER, p.GEOM_SPHERE], radii=[radius, 0.03], lengths=[0.004, 0.0],
        visualFramePositions=[[0, 0, 0.002], [0, 0, 0.04]], rgbaColors=[rgba, rgba],
        physicsClientId=client)
    return p.createMultiBody(0, -1, vis, [0.0, 0.0, FOOD_HIDDEN_Z], physicsClientId=client)


def place_food_marker(client: int, body: int, x: float, y: float, z: float | None) -> None:
    """Put a food marker on the surface at (x, y, z); ``z=None`` hides it."""
    pos = [0.0, 0.0, FOOD_HIDDEN_Z] if z is None else [x, y, z + 0.001]
    p.resetBasePositionAndOrientation(body, pos, [0, 0, 0, 1], physicsClientId=client)

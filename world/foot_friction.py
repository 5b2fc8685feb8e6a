"""Foot friction computed in the foot's own frame: the ``[physics] foot_contact = "anchor"`` model.

Why: Bullet bounds a contact's friction along directions it picks in the *world*
frame (the pyramid) or approximates the cone, and with our skid feet (friction
along the body 10x that across it) a fixed gait cycle then moves the body by
different amounts at different headings: the scripted turns scatter by 7-13% a
cycle with the pyramid and more with the cone (docs/world.md).
Here Bullet's foot friction is off, and each substep every foot in contact gets
a friction force of our own, the same at every heading:

* a *bristle* (anchor) model of Coulomb friction: a foot that touches down is
  anchored where it touched; while it sticks, a spring-damper pulls it back to its
  anchor, ``f = -K d - D v`` (d, v: the foot's displacement from the anchor and its
  velocity, in the contact plane);
* the bound is a box in the foot's frame: ``|f_x| <= mu_x N`` along the body's
  forward axis (projected into the contact plane), ``|f_y| <= mu_y N`` across it
  (N the contact's normal force, mu the foot's friction times the surface's);
  a component at its bound slides, and its anchor follows the foot, trailing it
  by ``bound / K`` (so a foot that stops sliding sticks, held at the bound).

The forces lag the solver by one substep (they use the contact forces and
velocities of the previous one; the feet's positions are PyBullet's cached link
frames, which are one substep older still); with K = 2000 N/m and D = 30 N s/m at
10 ms substeps that is stable, and a robot holding still facing up a slope creeps
0.003 mm per tick at 10 deg and 0.006 at 20 deg (measured; Bullet's pyramid: 0.01
and 0.14).

Cost: this is the anchor world's hot path (every substep, every robot). Per robot
and substep the model needs the contacts, with a foot down the feet's link states
and the body's orientation, and one external force per foot pushed. The world runs
it in C (``world/_anchor.c`` through :mod:`world.anchor_c`: the same Bullet
commands, the same arithmetic in the same order, the same numbers bit for bit);
this module is the model's definition, its tests' reference, and the world's
fallback where the C model cannot run. Written in Python a trot in the anchor world
ran at about 0.7x the ticks/s of one with Bullet's friction; in C at about the same
(``dacs bench world``, docs/performance.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

ANCHOR_K = 2000.0  # N/m
ANCHOR_D = 30.0    # N s/m

Vec = tuple[float, float, float]


@dataclass
class FootContact:
    """One foot's contact this substep (world frame), for :meth:`AnchorFriction.forces`."""
    normal: Vec            # from the surface toward the foot (need not be unit)
    force: float           # N, normal force (> 0)
    mu_x: float            # friction coefficient along the foot's forward axis
    mu_y: float            # ... across it
    position: Vec          # m, the foot's position
    velocity: Vec          # m/s, the foot's velocity
    forward: Vec           # the body's forward axis


@dataclass
class AnchorFriction:
    """The anchors of one robot's feet and the model above: :meth:`step` on plain
    tuples (the world calls it every substep), :meth:`forces` on :class:`FootContact`
    records (the same numbers)."""
    n_feet: int = 4
    k: float = ANCHOR_K
    d: float = ANCHOR_D
    anchors: list = field(default_factory=list)

    last: list = field(default_factory=list)  # the forces of the last call (the sensors read them)
    gain: list = field(default_factory=list)  # per foot, a factor on its friction (the world sets it)

    def __post_init__(self) -> None:
        if not self.anchors:
            self.anchors = [None] * self.n_feet
        if not self.last:
            self.last = [None] * self.n_feet
        if not self.gain:
            self.gain = [1.0] * self.n_feet

    def forces(self, contacts: list[FootContact | None]) -> list[Vec | None]:
        """The friction force (world frame) on each foot; None for a foot in the air,
        whose anchor is dropped."""
        out: list[Vec | None] = []
        anchors = self.anchors
        for i, c in enumerate(contacts):
            if c is None:
                anchors[i] = None
                out.append(None)
            else:  # one foot at a time: each has its own forward axis here
                self.anchors = [anchors[i] if j == i else None for j in range(self.n_feet)]
                out.append(self.step([(i, *c.normal, c.force, c.mu_x, c.mu_y, c.position, c.velocity)],
                                     c.forward)[i])
                anchors[i] = self.anchors[i]
        self.anchors = anchors
        self.last = out
        return out

    def lift(self) -> None:
        """Every foot in the air: all anchors dropped, no forces."""
        n = self.n_feet
        self.anchors = [None] * n
        self.last = [None] * n

    def step(self, feet, forward: Vec) -> list[Vec | None]:
        """The model for the feet in contact: ``feet`` a list of ``(foot, nx, ny, nz,
        normal force, mu_x, mu_y, position, velocity)`` (world frame; the normal (nx, ny,
        nz) from the surface toward the foot, need not be unit), ``forward`` the body's
        forward axis; the feet not listed are in the air (anchors dropped). Returns the
        force (world frame) on each foot, None for none.

        Written out scalar by scalar: it runs for every robot every substep, and with a
        few feet numpy's cost per call is larger than the arithmetic. On level ground
        (normal (0, 0, c), c > 0: the contact frame's tangents are horizontal) the frame
        is computed once for all feet and the terms that are zero there are left out;
        this gives the same numbers as the general case."""
        k, dmp = self.k, self.d
        old = self.anchors
        anchors: list = [None] * self.n_feet
        out: list[Vec | None] = [None] * self.n_feet
        fx, fy, fz = forward
        flat = None  # the level contact frame (ax, ay, bx, by), once; False: undefined
        last_n = None
        for i, nx, ny, nz, force, mu_x, mu_y, pos, vel in feet:
            if force <= 0.0:
                continue
            if nx == 0.0 and ny == 0.0 and nz > 0.0:
                if flat is None:
                    lt = math.sqrt(fx * fx + fy * fy)
                    flat = (fx / lt, fy / lt, -fy / lt, fx / lt) if lt >= 1e-9 else False
                if not flat:
                    continue
                ax, ay, bx, by = flat
                px, py, pz = pos
                vx, vy, _ = vel
                a = old[i]
                if a is None:
                    d1 = d2 = 0.0
                else:
                    dx, dy = px - a[0], py - a[1]
                    d1 = dx * ax + dy * ay
                    d2 = dx * bx + dy * by
                f1 = -k * d1 - dmp * (vx * ax + vy * ay)
                cap = mu_x * force
                if abs(f1) > cap:  # sliding: the anchor follows, so that the spring alone pulls with the bound
                    f1 = math.copysign(cap, f1)
                    d1 = -f1 / k
                f2 = -k * d2 - dmp * (vx * bx + vy * by)
                cap = mu_y * force
                if abs(f2) > cap:
                    f2 = math.copysign(cap, f2)
                    d2 = -f2 / k
                anchors[i] = (px - d1 * ax - d2 * bx, py - d1 * ay - d2 * by, pz)
                out[i] = (f1 * ax + f2 * bx, f1 * ay + f2 * by, 0.0)
                continue
            # any other plane: its frame from the normal and the forward axis
            ln = math.sqrt(nx * nx + ny * ny + nz * nz)
            n = (nx / ln, ny / ln, nz / ln)
            if n != last_n:
                last_n = n
                nx, ny, nz = n
                fn = fx * nx + fy * ny + fz * nz
                ax, ay, az = fx - fn * nx, fy - fn * ny, fz - fn * nz
                lt = math.sqrt(ax * ax + ay * ay + az * az)
                if lt < 1e-9:  # the forward axis along the normal: no defined skid direction
                    frame = None
                else:
                    ax, ay, az = ax / lt, ay / lt, az / lt
                    frame = (ax, ay, az, ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax)
            if frame is None:
                continue
            ax, ay, az, bx, by, bz = frame
            px, py, pz = pos
            vx, vy, vz = vel
            a = old[i]
            if a is None:
                d1 = d2 = 0.0
            else:
                dx, dy, dz = px - a[0], py - a[1], pz - a[2]
                d1 = dx * ax + dy * ay + dz * az
                d2 = dx * bx + dy * by + dz * bz
            f1 = -k * d1 - dmp * (vx * ax + vy * ay + vz * az)
            cap = mu_x * force
            if abs(f1) > cap:
                f1 = math.copysign(cap, f1)
                d1 = -f1 / k
            f2 = -k * d2 - dmp * (vx * bx + vy * by + vz * bz)
            cap = mu_y * force
            if abs(f2) > cap:
                f2 = math.copysign(cap, f2)
                d2 = -f2 / k
            anchors[i] = (px - d1 * ax - d2 * bx, py - d1 * ay - d2 * by, pz - d1 * az - d2 * bz)
            out[i] = (f1 * ax + f2 * bx, f1 * ay + f2 * by, f1 * az + f2 * bz)
        self.anchors = anchors
        self.last = out
        return out

    def state(self) -> tuple[list, list]:
        return list(self.anchors), list(self.last)

    def restore(self, state: tuple[list, list]) -> None:
        anchors, last = state
        self.anchors = [None if a is None else tuple(float(x) for x in a) for a in anchors]
        self.last = [None if f is None else tuple(float(x) for x in f) for f in last]

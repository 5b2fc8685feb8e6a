"""Foot friction computed in the foot's own frame: the ``[physics] foot_contact = "anchor"`` model.

Why: Bullet bounds a contact's friction along directions it picks in the *world*
frame (the pyramid) or approximates the cone, and with our skid feet (friction
along the body 10x that across it) a fixed gait cycle then moves the body by
different amounts at different headings: the scripted turns scatter by 7-13% a
cycle with the pyramid and more with the cone (README "The robot and the world").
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
velocities of the previous one); with K = 2000 N/m and D = 30 N s/m at 0.5 ms
substeps that is stable, and a robot holding still facing up a slope creeps 0.003 mm
per tick at 10 deg and 0.006 at 20 deg (measured; Bullet's pyramid: 0.01 and 0.14).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

ANCHOR_K = 2000.0  # N/m
ANCHOR_D = 30.0    # N s/m

Vec = tuple[float, float, float]


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@dataclass
class FootContact:
    """One foot's contact this substep (world frame; plain tuples: this runs 80 times a tick)."""
    normal: Vec            # from the surface toward the foot (need not be unit)
    force: float           # N, normal force (> 0)
    mu_x: float            # friction coefficient along the foot's forward axis
    mu_y: float            # ... across it
    position: Vec          # m, the foot's position
    velocity: Vec          # m/s, the foot's velocity
    forward: Vec           # the body's forward axis


@dataclass
class AnchorFriction:
    """The anchors of one robot's feet; :meth:`forces` is the model above."""
    n_feet: int = 4
    k: float = ANCHOR_K
    d: float = ANCHOR_D
    anchors: list = field(default_factory=list)

    last: list = field(default_factory=list)  # the forces of the last call (the sensors read them)

    def __post_init__(self) -> None:
        if not self.anchors:
            self.anchors = [None] * self.n_feet
        if not self.last:
            self.last = [None] * self.n_feet

    def forces(self, contacts: list[FootContact | None]) -> list[Vec | None]:
        """The friction force (world frame) on each foot; None for a foot in the air,
        whose anchor is dropped."""
        out: list[Vec | None] = []
        k, d = self.k, self.d
        for i, c in enumerate(contacts):
            if c is None or c.force <= 0.0:
                self.anchors[i] = None
                out.append(None)
                continue
            ln = math.sqrt(_dot(c.normal, c.normal))
            n = (c.normal[0] / ln, c.normal[1] / ln, c.normal[2] / ln)
            fn = _dot(c.forward, n)
            t1 = (c.forward[0] - fn * n[0], c.forward[1] - fn * n[1], c.forward[2] - fn * n[2])
            lt = math.sqrt(_dot(t1, t1))
            if lt < 1e-9:  # the foot's forward axis along the normal: no defined skid direction
                self.anchors[i] = None
                out.append(None)
                continue
            t1 = (t1[0] / lt, t1[1] / lt, t1[2] / lt)
            t2 = (n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0])
            pos = c.position
            a = self.anchors[i]
            if a is None:
                a = pos
            disp = (pos[0] - a[0], pos[1] - a[1], pos[2] - a[2])
            dl = [_dot(disp, t1), _dot(disp, t2)]
            vl = (_dot(c.velocity, t1), _dot(c.velocity, t2))
            f = [0.0, 0.0]
            for j, cap in enumerate((c.mu_x * c.force, c.mu_y * c.force)):
                fj = -k * dl[j] - d * vl[j]
                if abs(fj) > cap:  # sliding: the anchor follows, so that the spring alone pulls with the bound
                    fj = math.copysign(cap, fj)
                    dl[j] = -fj / k
                f[j] = fj
            self.anchors[i] = (pos[0] - dl[0] * t1[0] - dl[1] * t2[0], pos[1] - dl[0] * t1[1] - dl[1] * t2[1],
                               pos[2] - dl[0] * t1[2] - dl[1] * t2[2])
            out.append((f[0] * t1[0] + f[1] * t2[0], f[0] * t1[1] + f[1] * t2[1], f[0] * t1[2] + f[1] * t2[2]))
        self.last = out
        return out

    def state(self) -> tuple[list, list]:
        return list(self.anchors), list(self.last)

    def restore(self, state: tuple[list, list]) -> None:
        anchors, last = state
        self.anchors = [None if a is None else tuple(float(x) for x in a) for a in anchors]
        self.last = [None if f is None else tuple(float(x) for x in f) for f in last]

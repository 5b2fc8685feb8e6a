"""Where the feet meet the ground, for a :class:`~world.sim.Simulation`: the substance under
each foot and the body (friction factors, drag), a failed horizontal actuator's foot without
traction, and the friction itself, Bullet's or the anchor model's (:mod:`world.foot_friction`,
in C where it binds: :mod:`world.anchor_c`) applied every substep. A mixin of
:class:`~world.sim.Simulation`."""

from __future__ import annotations

import operator

import pybullet as p

from . import anchor_c
from .foot_friction import ANCHOR_D, ANCHOR_K
from .robot import N_LEGS, v_joint
from .robot_state import RobotState

_FOOT_LEG = {v_joint(leg): leg for leg in range(N_LEGS)}  # a foot's link -> its leg
_CONTACT_ORDER = operator.itemgetter(3, 5)  # a contact point's link on A, position on A


class FootContact:
    """Substances, traction and foot friction (a mixin of :class:`~world.sim.Simulation`)."""

    # ------------------------------------------------------------ substances
    def _update_substance(self, r: RobotState) -> None:
        if not self._any_substance:
            return
        c = self.client
        pos, _ = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
        sub = self.spec.substance_at(pos[0], pos[1])
        r.drag = sub.drag if sub is not None else 0.0
        states = p.getLinkStates(r.body, r.feet, physicsClientId=c)
        for leg, st in enumerate(states):
            fs = self.spec.substance_at(st[0][0], st[0][1])
            factor = fs.friction if fs is not None else 1.0
            if factor != r.foot_factor[leg]:
                r.foot_factor[leg] = factor
                if r.friction is None:  # else the anchor model reads the factor
                    self._set_bullet_foot_friction(r, leg)

    def _traction(self, r: RobotState, leg: int) -> float:
        """0 for the foot of a disabled horizontal actuator when ``h_fault = "no_traction"``, else 1."""
        return 0.0 if self._no_traction and (leg, "h") in r.disabled else 1.0

    def _set_bullet_foot_friction(self, r: RobotState, leg: int) -> None:
        f = r.foot_factor[leg]
        p.changeDynamics(r.body, r.feet[leg], physicsClientId=self.client,
                         lateralFriction=self.params.foot_friction * (1.0 if f is None else f) * self._traction(r, leg))

    def _apply_drag(self) -> None:
        if not self._any_substance:
            return
        c = self.client
        for r in self._robots.values():
            if r.drag > 0.0:
                lin, _ = p.getBaseVelocity(r.body, physicsClientId=c)
                pos, _ = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
                p.applyExternalForce(r.body, -1, [-r.drag * v for v in lin], pos, p.WORLD_FRAME,
                                     physicsClientId=c)

    def _apply_foot_friction(self) -> None:
        """foot_contact = "anchor": each foot's friction force for this substep
        (:mod:`world.foot_friction`), from the last substep's contacts.

        The hot path of the anchor world (every substep, every robot): per robot one
        getContactPoints and, with a foot down, one getLinkStates of the feet down, one
        getBasePositionAndOrientation and one applyExternalForce per foot pushed."""
        if not self._own_friction:  # Bullet's friction: nothing to do, every substep
            return
        ff, lateral = self.params.foot_friction, self.params.foot_lateral
        if self._anchor_c is not None:  # the same, in C (world/anchor_c.py)
            self._anchor_c.substep(self._c_feet, ff, lateral)
            return
        c = self.client
        surface, links_of = self._surface_mu, self._foot_links
        for r in self._robots.values():
            fr = r.friction
            if fr is None:
                continue
            body = r.body
            cps = p.getContactPoints(bodyA=body, physicsClientId=c)
            if len(cps) > 1:  # in a fixed order, so that the sums do not depend on the order Bullet lists them in
                cps = sorted(cps, key=_CONTACT_ORDER)
            down: dict[int, list] = {}  # leg -> [normal x, y, z (sum of N n), N, its last contact]
            for cp in cps:
                fn = cp[9]
                if fn <= 0.0 or cp[2] == body:
                    continue
                leg = _FOOT_LEG.get(cp[3])
                if leg is None:
                    continue
                nb = cp[7]  # on B, pointing from B (the surface) to A (the foot)
                acc = down.get(leg)
                if acc is None:  # the sums start from 0.0 (so a -0.0 term gives 0.0, as it always did)
                    down[leg] = [0.0 + fn * nb[0], 0.0 + fn * nb[1], 0.0 + fn * nb[2], 0.0 + fn, cp]
                else:
                    acc[0] += fn * nb[0]
                    acc[1] += fn * nb[1]
                    acc[2] += fn * nb[2]
                    acc[3] += fn
                    acc[4] = cp
            if not down:
                fr.lift()
                continue
            legs = tuple(down)  # in leg order: the contacts are sorted by link, v_joint(leg) rises with leg
            links = links_of.get(legs)
            if links is None:
                links = links_of[legs] = [r.feet[leg] for leg in legs]
            states = p.getLinkStates(body, links, computeLinkVelocity=1, physicsClientId=c)
            m = p.getMatrixFromQuaternion(p.getBasePositionAndOrientation(body, physicsClientId=c)[1])
            gain = fr.gain
            feet = []
            for leg, st in zip(legs, states):
                nx, ny, nz, n, cp = down[leg]
                mu = surface.get((cp[2], cp[4]))
                if mu is None:
                    mu = self._surface_friction(cp[2], cp[4])
                mx = ff * mu * gain[leg]
                feet.append((leg, nx, ny, nz, n, mx, mx * lateral, st[0], st[6]))
            out = fr.step(feet, (m[0], m[3], m[6]))
            for leg, link, st in zip(legs, links, states):
                fw = out[leg]
                if fw is not None:
                    p.applyExternalForce(body, link, fw, st[0], p.WORLD_FRAME, physicsClientId=c)

    def _bind_anchor_c(self):
        """The anchor model in C where it can run here (every robot's feet then keep
        their state in C); None: the Python model."""
        if not anchor_c.ENABLED:
            return None
        b = anchor_c.bind(self.client, self._surface_friction)
        if b is not None:
            for r in self._robots.values():
                r.friction = anchor_c.feet(r.body, r.feet, ANCHOR_K, ANCHOR_D)
            self._c_feet = [r.friction for r in self._robots.values()]
        return b

    def _friction_gains(self, r: RobotState) -> None:
        """Per foot, its friction factor (substance) x its traction (faults), for the
        anchor model: they change only between ticks."""
        if r.friction is not None:
            r.friction.gain = [(1.0 if f is None else f) * self._traction(r, leg)
                               for leg, f in enumerate(r.foot_factor)]

    def _surface_friction(self, body: int, link: int) -> float:
        key = (body, link)
        if key not in self._surface_mu:
            self._surface_mu[key] = p.getDynamicsInfo(body, link, physicsClientId=self.client)[1]
        return self._surface_mu[key]

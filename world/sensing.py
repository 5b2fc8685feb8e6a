"""A robot's readings (:mod:`world.sensors`) from a :class:`~world.sim.Simulation`: foot
forces, actuator positions, belly contact, pose and motion, work, and the rays that feel walls
and see cliffs ahead (one batch per tick for every robot). A mixin of
:class:`~world.sim.Simulation`."""

from __future__ import annotations

import math

import pybullet as p

from . import sensors as S
from .robot import N_LEGS, h_joint, v_joint
from .robot_state import ALL_JOINTS, RobotState
from .terrain import TERRAIN_GROUP


class Sensing:
    """A robot's readings and the rays (a mixin of :class:`~world.sim.Simulation`)."""

    # ------------------------------------------------------------ sensing
    @staticmethod
    def _faults(r: RobotState) -> list:
        return [[leg, d] for leg, d in sorted(r.disabled)]

    def _rays(self, robots: list[RobotState]):
        """Per robot: (position, orientation, terrain z under the body centre or None,
        cliff ahead), from two rays per robot that see terrain only (one batch call)."""
        c = self.client
        starts, ends, poses = [], [], []
        for r in robots:
            pos, orn = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
            m = p.getMatrixFromQuaternion(orn)
            fx, fy = m[0], m[3]
            n = math.hypot(fx, fy) or 1.0
            ax, ay = pos[0] + S.CLIFF_LOOKAHEAD_M * fx / n, pos[1] + S.CLIFF_LOOKAHEAD_M * fy / n
            feet_z = pos[2] - self.params.stand_height
            # rays start high above the robot so that they never start inside terrain
            starts += [[pos[0], pos[1], pos[2] + 5.0], [ax, ay, pos[2] + 5.0]]
            ends += [[pos[0], pos[1], pos[2] - 20.0], [ax, ay, feet_z - S.CLIFF_DROP_M]]
            poses.append((pos, orn))
        hits = p.rayTestBatch(starts, ends, collisionFilterMask=TERRAIN_GROUP, physicsClientId=c)
        out = []
        for i, (pos, orn) in enumerate(poses):
            down, ahead = hits[2 * i], hits[2 * i + 1]
            under = down[3][2] if down[0] >= 0 else None
            out.append((pos, orn, under, ahead[0] < 0))
        return out

    def _read(self, r: RobotState, ray) -> dict:
        c, pr = self.client, self.params
        pos, orn, under, cliff = ray
        m = p.getMatrixFromQuaternion(orn)
        # body axes in world coordinates (columns of the rotation matrix)
        fwd = (m[0], m[3], m[6])
        up = (m[2], m[5], m[8])
        hz = pr.body_half_extents[2]
        foot = [[0.0, 0.0] for _ in range(N_LEGS)]
        belly_force = 0.0
        belly_contact = False
        wall_contact = False
        walls = self.terrain.wall_ids
        foot_link = {v_joint(leg): leg for leg in range(N_LEGS)}
        for cp in p.getContactPoints(bodyA=r.body, physicsClientId=c):
            if cp[1] == r.body:
                link, other, on_me, nrm, sign = cp[3], cp[2], cp[5], cp[7], 1.0
            else:  # reported the other way round
                link, other, on_me, nrm, sign = cp[4], cp[1], cp[6], cp[7], -1.0
            dist = cp[8]
            if other in walls and dist <= S.CONTACT_DIST_M:
                wall_contact = True
            fn, f1, d1, f2, d2 = cp[9], cp[10], cp[11], cp[12], cp[13]
            # force on our link: normal along contactNormalOnB (B -> A); PyBullet reports
            # the friction as acting on B, so it enters with a minus sign
            fvec = [sign * (fn * nrm[k] - f1 * d1[k] - f2 * d2[k]) for k in range(3)]
            if link in foot_link:
                leg = foot_link[link]
                foot[leg][0] += fvec[0] * up[0] + fvec[1] * up[1] + fvec[2] * up[2]
                foot[leg][1] += fvec[0] * fwd[0] + fvec[1] * fwd[1] + fvec[2] * fwd[2]
            elif link == -1:
                rel = [on_me[k] - pos[k] for k in range(3)]
                z_local = rel[0] * up[0] + rel[1] * up[1] + rel[2] * up[2]
                if z_local <= -hz + S.BELLY_BAND_M:
                    belly_force += fn
                    if dist <= S.CONTACT_DIST_M:
                        belly_contact = True
        if r.friction is not None:  # foot_contact = "anchor": the friction is ours, not in the contacts
            for leg, fr in enumerate(r.friction.last):
                if fr is not None:
                    foot[leg][0] += fr[0] * up[0] + fr[1] * up[1] + fr[2] * up[2]
                    foot[leg][1] += fr[0] * fwd[0] + fr[1] * fwd[1] + fr[2] * fwd[2]
        js = p.getJointStates(r.body, ALL_JOINTS, physicsClientId=c)
        lpos = [[float(js[v_joint(leg)][0]), float(js[h_joint(leg)][0])] for leg in range(N_LEGS)]
        roll, pitch, yaw = p.getEulerFromQuaternion(orn)
        # motion in the heading frame at the tick start
        p0, o0 = r.pose0
        m0 = p.getMatrixFromQuaternion(o0)
        # heading = direction of the body's forward axis projected on the ground
        motion = S.heading_motion(p0[0], p0[1], math.atan2(m0[3], m0[0]),
                                  pos[0], pos[1], math.atan2(m[3], m[0]))
        # fall detection
        if pos[2] < self.spec.floor_z:
            r.fallen = True
        standing = under is not None and pos[2] - under < pr.stand_height + 0.05
        if standing:
            if under < r.ground_ref - S.FALL_DROP_M:
                r.fallen = True
            r.ground_ref = under
        elif pos[2] < r.ground_ref + pr.stand_height - S.FALL_DROP_M:
            r.fallen = True
        sub = self.spec.substance_at(pos[0], pos[1]) if self._any_substance else None
        force = [[float(fv), float(fh)] for fv, fh in foot]
        return {
            "force": force,
            "force_q": [[S.quantize_force(fv, S.FORCE_DEADBAND_N),
                         S.quantize_force(fh, S.FORCE_DEADBAND_H_N)] for fv, fh in force],
            "pos": lpos,
            "pos_q": [[S.quantize_position(lv), S.quantize_position(lh)] for lv, lh in lpos],
            "belly_force": float(belly_force),
            "belly_contact": bool(belly_contact),
            "motion": [float(x) for x in motion],
            "pose": [float(pos[0]), float(pos[1]), float(pos[2]), float(roll), float(pitch), float(yaw)],
            "work": float(r.work),
            "substance": sub.name if sub is not None else "ground",
            "wall_contact": bool(wall_contact),
            "cliff_ahead": bool(cliff),
            "fallen": bool(r.fallen),
            "faults": self._faults(r),
        }

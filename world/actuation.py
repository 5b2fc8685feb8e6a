"""The actuators of a :class:`~world.sim.Simulation`'s robots: each leg's vertical and
horizontal linear actuator follows a trapezoidal reference (speed and acceleration limits of
:class:`~world.robot.QuadrupedParams`) with a force-limited PyBullet position motor; a
disabled actuator's motor is off. A mixin of :class:`~world.sim.Simulation` (it uses its
client, parameters and robots); the motion profile itself is pure (:func:`trapezoid`,
:func:`profile`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pybullet as p

from .robot import H_EX, H_RT, HOLD, N_LEGS, V_EX, V_RT, h_joint, v_joint
from .robot_state import START_H, RobotState


def trapezoid(d: float, vmax: float, amax: float) -> tuple[float, float, float]:
    """(accel time, duration, peak speed) of a trapezoidal move of length d >= 0 (s, m/s)."""
    if d * amax >= vmax * vmax:
        ta = vmax / amax
        return ta, d / vmax + ta, vmax
    ta = math.sqrt(d / amax)
    return ta, 2.0 * ta, amax * ta


def profile(plan: tuple, t: float) -> tuple[float, float]:
    """Reference (position, velocity) of ``plan`` at time ``t`` after the tick start."""
    q0, delta, ta, T, vp, delay = plan
    t -= delay
    sgn = 1.0 if delta >= 0 else -1.0
    d = abs(delta)
    if t <= 0.0:
        return q0, 0.0
    if t >= T:
        return q0 + delta, 0.0
    a = vp / ta if ta > 0 else 0.0
    if t < ta:
        s, v = 0.5 * a * t * t, a * t
    elif t <= T - ta:
        s, v = 0.5 * a * ta * ta + vp * (t - ta), vp
    else:
        r = T - t
        s, v = d - 0.5 * a * r * r, a * r
    return q0 + sgn * s, sgn * v


class Actuation:
    """The actuators' references and motors (a mixin of :class:`~world.sim.Simulation`)."""

    def _set_start_joints(self, r: RobotState) -> None:
        pr = self.params
        r.h_target = [START_H[leg] * pr.h_limit for leg in range(N_LEGS)]
        r.v_target = [pr.v_limit] * N_LEGS
        for leg in range(N_LEGS):
            p.resetJointState(r.body, h_joint(leg), r.h_target[leg], 0.0, physicsClientId=self.client)
            p.resetJointState(r.body, v_joint(leg), r.v_target[leg], 0.0, physicsClientId=self.client)

    # ------------------------------------------------------------ motors
    def _send_motors(self, r: RobotState) -> None:
        """(Re)configure all 8 motors: disabled ones free, the others tracking their targets."""
        c, pr = self.client, self.params
        r.enabled, r.forces = [], []
        r.force_of = {}
        for leg in range(N_LEGS):
            for d, joint, force in (("h", h_joint(leg), pr.h_force), ("v", v_joint(leg), pr.v_force)):
                if (leg, d) in r.disabled:
                    p.setJointMotorControl2(r.body, joint, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                            force=0.0, physicsClientId=c)
                    r.plan.pop(joint, None)
                    r.active.discard(joint)
                else:
                    r.enabled.append(joint)
                    r.forces.append(force)
                    r.force_of[joint] = force
        r.kp = [pr.position_gain] * len(r.enabled)
        r.kd = [pr.velocity_gain] * len(r.enabled)
        self._drive(r)

    def _target(self, r: RobotState, joint: int) -> float:
        leg, kind = divmod(joint, 2)
        return r.v_target[leg] if kind else r.h_target[leg]

    def _drive(self, r: RobotState, only_planned: bool = False) -> None:
        """Send the references of all enabled joints, or only of those still moving (one call).

        A plan that has ended is sent once more (its end point, zero speed) and dropped
        from the moving set.
        """
        js, qs, vs, fs = [], [], [], []
        t = r.plan_t
        plan = r.plan
        if only_planned:
            for j in list(r.active):
                pl = plan[j]
                q, v = profile(pl, t)
                if t >= pl[3] + pl[5]:
                    r.active.discard(j)
                js.append(j)
                qs.append(q)
                vs.append(v)
                fs.append(r.force_of[j])
        else:
            for j in r.enabled:
                pl = plan.get(j)
                if pl is None:
                    q, v = self._target(r, j), 0.0
                else:
                    q, v = profile(pl, t)
                js.append(j)
                qs.append(q)
                vs.append(v)
                fs.append(r.force_of[j])
        if js:
            n = len(js)
            p.setJointMotorControlArray(r.body, js, p.POSITION_CONTROL, targetPositions=qs,
                                        targetVelocities=vs, forces=fs,
                                        positionGains=r.kp[:n], velocityGains=r.kd[:n],
                                        physicsClientId=self.client)

    def _plan(self, r: RobotState, joint: int, target: float) -> None:
        """Plan a trapezoidal reference for ``joint`` from where it is now to ``target``.

        It starts at the end of the joint's finished plan, else at the measured position.
        """
        old = r.plan.get(joint)
        if old is not None and r.plan_t >= old[3] + old[5]:
            start = old[0] + old[1]
        else:
            start = p.getJointState(r.body, joint, physicsClientId=self.client)[0]
        delta = target - start
        vmax, amax, delay = self._limits(joint, delta)
        ta, T, vp = trapezoid(abs(delta), vmax, amax)
        r.plan[joint] = (start, delta, ta, T, vp, delay)

    def _limits(self, joint: int, delta: float) -> tuple[float, float, float]:
        """(speed, acceleration, start delay) of a move of ``joint`` by ``delta``."""
        pr = self.params
        if joint % 2 == 0:
            return pr.h_speed, pr.h_accel, 0.0
        if delta < 0:   # retracting = lifting the foot
            return pr.lift_speed, pr.lift_accel, pr.lift_delay
        return pr.v_speed, pr.v_accel, 0.0

    def _apply_actions(self, r: RobotState, acts: Sequence[int]) -> None:
        """Set new stroke-end targets; plan a reference trajectory for each changed joint."""
        pr = self.params
        changed = []
        for leg, a in enumerate(acts):
            if a == HOLD:
                continue
            if a in (V_EX, V_RT):
                if (leg, "v") in r.disabled:
                    continue
                t = pr.v_limit if a == V_EX else -pr.v_limit
                if t != r.v_target[leg]:
                    r.v_target[leg] = t
                    changed.append((v_joint(leg), t))
            elif a in (H_EX, H_RT):
                if (leg, "h") in r.disabled:
                    continue
                t = pr.h_limit if a == H_EX else -pr.h_limit
                if t != r.h_target[leg]:
                    r.h_target[leg] = t
                    changed.append((h_joint(leg), t))
        # finished plans are dropped; the clock restarts for the new ones
        unfinished = {j: pl for j, pl in r.plan.items() if r.plan_t < pl[3] + pl[5]}
        for j, target in changed:
            self._plan(r, j, target)
        keep = {j: r.plan[j] for j, _ in changed}
        # an unfinished plan that was not replaced continues from where it is now
        for j, pl in unfinished.items():
            if j not in keep:
                q, _ = profile(pl, r.plan_t)
                rest = pl[0] + pl[1] - q
                vmax, amax, _delay = self._limits(j, rest)
                ta, T, vp = trapezoid(abs(rest), vmax, amax)
                keep[j] = (q, rest, ta, T, vp, 0.0)
        for j in [j for j in keep if j not in r.force_of]:   # disabled joints have no plan
            del keep[j]
        r.plan = keep
        r.active = set(keep)
        r.plan_t = 0.0
        r.moving = bool(keep)

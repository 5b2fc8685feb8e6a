"""The quadruped world: one PyBullet client (DIRECT mode), one or more robots, lockstep ticks.

A *tick* applies one action per leg (an index into :data:`ACTIONS`) to every robot, runs
``physics.substeps`` calls of stepSimulation (default 20 x 0.01 s = 0.2 s) and returns
the readings (:mod:`world.sensors`) of every robot.

Actions per leg: ``hold`` keeps both actuators' targets; ``v_ex`` / ``v_rt`` set the
vertical target to the extended (foot down) / retracted end of its stroke; ``h_ex`` /
``h_rt`` set the horizontal target to the front / rear end. A changed target starts a
trapezoidal reference (speed and acceleration limits in :class:`QuadrupedParams`) that a
force-limited PyBullet position motor follows; the longest move (a retraction: 0.06 s
delay + 0.126 s) ends 0.014 s before the tick does, a horizontal stroke takes 0.179 s.
An actuator driven to an end stays there.

Faults (paper Sec. IV malfunction): a disabled actuator's motor is switched off (force 0)
and its joint gets a tiny damping (``QuadrupedParams.fault_damping``), so the joint slides
freely between its end stops: a disabled horizontal actuator still carries vertical load
but pushes nothing horizontally (its end stops still hold); a disabled vertical one hangs
extended in the air and collapses to retracted when it carries load. With ``[physics]
h_fault = "no_traction"`` a disabled horizontal actuator's foot also loses its friction
(restored with the actuator), so no horizontal force passes at all, end stops or not: the
paper's leg that "can support only a vertical load". Commands to a
disabled actuator are ignored; on restoring, its target is the stroke end nearest its
position.

Several robots share the world and are stepped by the same stepSimulation loop;
auto-placed robots are ``WorldSpec.robot_spacing`` apart (default 2 m). A robot stepped with
others gives bit-identical readings to the same robot alone at the same start pose
(unless they share food: who eats an item changes what the others smell). Nothing
depends on wall-clock time: identical calls give identical readings.

Food (world file ``[food]``, :mod:`world.food`): items on the ground, each drawn as a
visual-only disc of the eating radius with a ball on it (no collision). After a tick's
physics every robot eats the present items within ``radius`` of its body centre
(``food_eaten``), and eaten items due back come back (``respawn`` "random" in
``region``, away from walls, cliffs, robots and other items; "same"; or "never") after
``respawn_delay_ticks``. The random spots come from a generator seeded by ``seed``:
the same seed gives the same run, another seed other spots. Each robot smells the
nearest present item (``food_bearing``, ``food_distance``). A substance region named
"food" is something else: a patch of surface (``substance``).

Falls (world file ``[falls] reset_after_ticks = N``): a robot that fell (``fell`` on
the tick it did, ``fallen`` from then on) is put back at its settled start pose N ticks
later, within :meth:`Simulation.step`: that tick's readings are the start readings with
``reset = True``. The only robot of a world is put back by restoring the state saved at
construction (the food and the tick count left as they are): with Bullet's friction
exactly as a fresh start, with ``foot_contact = "anchor"`` closely (that friction reads
Bullet's contact cache, which the saved state does not hold: as after :meth:`reset`);
one of several like ``reset(robot)``. Faults stay. Without ``[falls]`` a fallen robot
stays fallen until :meth:`Simulation.reset`.

Speed (``python -m world.bench``: best of 3 x 300 ticks of the forward gait, on a 2-core
machine shared with other work, five runs): 1 robot 690-845 ticks/s; 4 robots 137-214
ticks/s (546-857 robot-ticks/s); 8 robots 89-109 ticks/s (715-874 robot-ticks/s); the
cost per robot-tick at 8 robots is 0.96-1.04 x that at 1 robot. About 80 % of the time is
stepSimulation (a Featherstone multibody with 8 prismatic links per robot, ~45-60 us a
substep); the rest is the per-substep reference update and work sum.

Other behaviour worth knowing: a robot holding still facing up a slope creeps downhill
by 0.01 mm per tick at 10 deg, 0.14 at 20 deg and 0.48 at 24 deg; standing across a
slope steeper than about 3 deg it slides (:mod:`world.robot`, "Friction"); the scripted
forward gait veers by up to 1 deg per cycle.
"""

from __future__ import annotations

import copy
import math
import operator
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pybullet as p

from . import sensors as S
from .food import FoodState
from . import anchor_c
from .foot_friction import ANCHOR_D, ANCHOR_K, AnchorFriction
from .robot import (ACTIONS, H_EX, H_RT, HOLD, N_LEGS, V_EX, V_RT, QuadrupedParams,
                    build_quadruped, h_joint, v_joint)
from .terrain import ROBOT_GROUP, TERRAIN_GROUP, Terrain
from .worldfile import WorldSpec

# Horizontal start position (-1 rear, +1 front) of each leg: a diagonal stance, legs 0 and
# 2 rear, 1 and 3 front; all feet down. The scripted gaits start from it.
START_H = (-1, 1, -1, 1)
_ALL_JOINTS = list(range(2 * N_LEGS))
_FOOT_LEG = {v_joint(leg): leg for leg in range(N_LEGS)}  # a foot's link -> its leg
_CONTACT_ORDER = operator.itemgetter(3, 5)  # a contact point's link on A, position on A


class _Robot:
    """Per-robot state of a :class:`Simulation` (internal)."""

    __slots__ = ("name", "index", "body", "start_pos", "start_orn", "h_target", "v_target",
                 "disabled", "foot_factor", "drag", "work", "readings", "ground_ref",
                 "fallen", "pose0", "snapshot", "snapshot_readings", "feet", "plan", "plan_t",
                 "moving", "active", "force_of", "enabled", "forces", "kp", "kd", "friction",
                 "friction_snapshot", "fall_tick", "falls_total", "food_total", "reset_mark")

    def __init__(self, name: str, index: int):
        self.name = name
        self.index = index
        self.disabled: set[tuple[int, str]] = set()
        self.foot_factor: list[float | None] = [1.0] * N_LEGS
        self.drag = 0.0
        self.work = 0.0
        self.fallen = False
        self.feet = [v_joint(leg) for leg in range(N_LEGS)]
        # joint -> reference trajectory (start, delta, t_acc, duration, v_peak, delay)
        self.plan: dict[int, tuple] = {}
        self.plan_t = 0.0                 # s since the tick started
        self.moving = False               # some joint of this robot still follows a plan
        self.active: set[int] = set()     # joints whose plan has not been sent to its end
        self.force_of: dict[int, float] = {}
        self.enabled: list[int] = []
        self.forces: list[float] = []
        self.kp: list[float] = []
        self.kd: list[float] = []
        self.friction: AnchorFriction | None = None  # foot_contact = "anchor"
        self.friction_snapshot: tuple = ([], [])
        self.fall_tick: int | None = None  # the tick it last fell on, while fallen
        self.falls_total = 0
        self.food_total = 0
        self.reset_mark = False           # the next tick's readings say reset = True


def _trapezoid(d: float, vmax: float, amax: float) -> tuple[float, float, float]:
    """(accel time, duration, peak speed) of a trapezoidal move of length d >= 0 (s, m/s)."""
    if d * amax >= vmax * vmax:
        ta = vmax / amax
        return ta, d / vmax + ta, vmax
    ta = math.sqrt(d / amax)
    return ta, 2.0 * ta, amax * ta


def _profile(plan: tuple, t: float) -> tuple[float, float]:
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


class Simulation:
    """The physics of one world. See the module docstring; readings in :mod:`world.sensors`."""

    def __init__(self, spec: WorldSpec | None = None, robots: Sequence[str] = ("r0",),
                 seed: int = 0, params: QuadrupedParams | None = None):
        self.spec = spec if spec is not None else WorldSpec()
        self.params = params if params is not None else QuadrupedParams()
        self.seed = int(seed)  # the physics has no random element; food respawns draw from it
        if isinstance(robots, str) or not isinstance(robots, Iterable):
            raise ValueError(f"robots must be a sequence of names, got {robots!r}")
        names = list(robots)
        if not names:
            raise ValueError("robots must name at least one robot")
        for n in names:
            if not isinstance(n, str) or not n:
                raise ValueError(f"robot names must be non-empty strings, got {n!r}")
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be unique, got {names!r}")
        ph = self.spec.physics
        self.dt = ph.timestep
        self.substeps = ph.substeps
        self.client = p.connect(p.DIRECT)
        self._closed = False
        try:
            self._build(names)
        except BaseException:
            self.close()
            raise

    def _build(self, names: list[str]) -> None:
        ph = self.spec.physics
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -ph.gravity, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=ph.timestep, numSubSteps=0,
                                    numSolverIterations=ph.solver_iterations,
                                    enableConeFriction=int(ph.cone_friction),
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        self.terrain = Terrain(c, self.spec)
        self._surface_mu: dict[tuple[int, int], float] = {}
        self._foot_links: dict[tuple, list[int]] = {}  # legs -> their feet's links (the anchor model)
        self._robots: dict[str, _Robot] = {}
        for i, name in enumerate(names):
            self._robots[name] = self._add_robot(name, i)
        self._any_substance = bool(self.spec.substances)
        self._no_traction = self.spec.physics.h_fault == "no_traction"
        self._own_friction = any(r.friction is not None for r in self._robots.values())
        self._anchor_c = self._bind_anchor_c() if self._own_friction else None
        for r in self._robots.values():
            self._update_substance(r)
            self._send_motors(r)
        for r in self._robots.values():
            self._friction_gains(r)
        for _ in range(ph.settle_substeps):
            self._apply_drag()
            self._apply_foot_friction()
            p.stepSimulation(physicsClientId=c)
        self._tick = 0   # ticks stepped since construction or the last full reset
        self.food = (FoodState(self.spec.food, self.terrain, self.seed, c, self.spec.source)
                     if self.spec.food is not None else None)
        self._food_snapshot = self.food.state() if self.food is not None else None
        for r in self._robots.values():
            pos, orn = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
            r.pose0 = (pos, orn)
            ground = self.terrain.height_at(pos[0], pos[1])
            r.ground_ref = ground if ground is not None else pos[2] - self.params.stand_height
            r.work = 0.0
            r.readings = self._read(r, self._rays([r])[0])
            self._add_events(r, r.readings, eaten=0, fell=False, reset=False)
            r.snapshot = self._capture(r)
            r.snapshot_readings = r.readings
            r.friction_snapshot = r.friction.state() if r.friction else ([], [])
        self._state = p.saveState(physicsClientId=c)

    # ------------------------------------------------------------ construction
    def _add_robot(self, name: str, index: int) -> _Robot:
        r = _Robot(name, index)
        start = self.spec.start_for(name, index)
        x, y = start.position
        z = self.terrain.height_at(x, y)
        if z is None:
            raise ValueError(f"robot {name!r} starts at ({x}, {y}) over no terrain")
        r.start_pos = [x, y, z + self.params.stand_height + 0.002]
        r.start_orn = p.getQuaternionFromEuler([0, 0, math.radians(start.yaw_deg)])
        r.body = build_quadruped(self.client, self.params, r.start_pos, r.start_orn)
        if self.spec.physics.foot_contact == "anchor":  # the feet's friction is ours, not Bullet's
            r.friction = AnchorFriction(N_LEGS)
            for link in r.feet:
                p.changeDynamics(r.body, link, lateralFriction=0.0, physicsClientId=self.client)
        for link in range(-1, 2 * N_LEGS):
            p.setCollisionFilterGroupMask(r.body, link, ROBOT_GROUP, -1, physicsClientId=self.client)
        self._set_start_joints(r)
        return r

    def _set_start_joints(self, r: _Robot) -> None:
        pr = self.params
        r.h_target = [START_H[leg] * pr.h_limit for leg in range(N_LEGS)]
        r.v_target = [pr.v_limit] * N_LEGS
        for leg in range(N_LEGS):
            p.resetJointState(r.body, h_joint(leg), r.h_target[leg], 0.0, physicsClientId=self.client)
            p.resetJointState(r.body, v_joint(leg), r.v_target[leg], 0.0, physicsClientId=self.client)

    def _capture(self, r: _Robot):
        c = self.client
        pos, orn = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
        lin, ang = p.getBaseVelocity(r.body, physicsClientId=c)
        js = [(s[0], s[1]) for s in p.getJointStates(r.body, _ALL_JOINTS, physicsClientId=c)]
        return pos, orn, lin, ang, js, list(r.h_target), list(r.v_target), r.ground_ref

    # ------------------------------------------------------------ motors
    def _send_motors(self, r: _Robot) -> None:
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

    def _target(self, r: _Robot, joint: int) -> float:
        leg, kind = divmod(joint, 2)
        return r.v_target[leg] if kind else r.h_target[leg]

    def _drive(self, r: _Robot, only_planned: bool = False) -> None:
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
                q, v = _profile(pl, t)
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
                    q, v = _profile(pl, t)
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

    def _plan(self, r: _Robot, joint: int, target: float) -> None:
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
        ta, T, vp = _trapezoid(abs(delta), vmax, amax)
        r.plan[joint] = (start, delta, ta, T, vp, delay)

    def _limits(self, joint: int, delta: float) -> tuple[float, float, float]:
        """(speed, acceleration, start delay) of a move of ``joint`` by ``delta``."""
        pr = self.params
        if joint % 2 == 0:
            return pr.h_speed, pr.h_accel, 0.0
        if delta < 0:   # retracting = lifting the foot
            return pr.lift_speed, pr.lift_accel, pr.lift_delay
        return pr.v_speed, pr.v_accel, 0.0

    def _apply_actions(self, r: _Robot, acts: Sequence[int]) -> None:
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
                q, _ = _profile(pl, r.plan_t)
                rest = pl[0] + pl[1] - q
                vmax, amax, _delay = self._limits(j, rest)
                ta, T, vp = _trapezoid(abs(rest), vmax, amax)
                keep[j] = (q, rest, ta, T, vp, 0.0)
        for j in [j for j in keep if j not in r.force_of]:   # disabled joints have no plan
            del keep[j]
        r.plan = keep
        r.active = set(keep)
        r.plan_t = 0.0
        r.moving = bool(keep)

    # ------------------------------------------------------------ substances
    def _update_substance(self, r: _Robot) -> None:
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

    def _traction(self, r: _Robot, leg: int) -> float:
        """0 for the foot of a disabled horizontal actuator when ``h_fault = "no_traction"``, else 1."""
        return 0.0 if self._no_traction and (leg, "h") in r.disabled else 1.0

    def _set_bullet_foot_friction(self, r: _Robot, leg: int) -> None:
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

    def _friction_gains(self, r: _Robot) -> None:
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

    # ------------------------------------------------------------ API
    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(self._robots)

    def body_id(self, robot: str) -> int:
        """PyBullet body id of ``robot`` (for tools; the physics client is ``self.client``)."""
        return self._robot(robot).body

    def _robot(self, robot: str) -> _Robot:
        try:
            return self._robots[robot]
        except (KeyError, TypeError):
            raise ValueError(f"unknown robot {robot!r} (robots: {', '.join(self._robots)})") from None

    def _check_actions(self, actions: Mapping[str, Sequence[int]]) -> dict[str, list[int]]:
        if not isinstance(actions, Mapping):
            raise ValueError("actions must be a mapping robot -> 4 action indices, "
                             f"got {type(actions).__name__}")
        out = {}
        for name, acts in actions.items():
            if name not in self._robots:
                raise ValueError(f"unknown robot {name!r} in actions (robots: {', '.join(self._robots)})")
            if isinstance(acts, (str, bytes)) or not isinstance(acts, Sequence | np.ndarray):
                raise ValueError(f"actions for robot {name!r} must be a list of {N_LEGS} indices, "
                                 f"got {acts!r}")
            if len(acts) != N_LEGS:
                raise ValueError(f"actions for robot {name!r} must have length {N_LEGS} (one per leg), "
                                 f"got length {len(acts)}")
            idx = []
            for leg, a in enumerate(acts):
                if isinstance(a, bool):
                    raise ValueError(f"action for robot {name!r} leg {leg} must be an integer index, "
                                     f"got {a!r}")
                try:
                    a = operator.index(a)
                except TypeError:
                    raise ValueError(f"action for robot {name!r} leg {leg} must be an integer index "
                                     f"0..{len(ACTIONS) - 1}, got {a!r}") from None
                if not 0 <= a < len(ACTIONS):
                    raise ValueError(f"action for robot {name!r} leg {leg} out of range: {a} "
                                     f"(expected 0..{len(ACTIONS) - 1}, {ACTIONS})")
                idx.append(a)
            out[name] = idx
        return out

    def step(self, actions: Mapping[str, Sequence[int]]) -> dict[str, dict]:
        """Apply one action per leg to each robot (missing robots hold) and simulate one tick.

        Returns ``{robot: readings}`` for every robot (see :mod:`world.sensors`).
        """
        self._check_open()
        acts = self._check_actions(actions)
        c, dt = self.client, self.dt
        robots = list(self._robots.values())
        for r in robots:
            if r.name in acts:
                self._apply_actions(r, acts[r.name])
            self._update_substance(r)
            r.pose0 = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
            r.work = 0.0
            self._friction_gains(r)
        get_states = p.getJointStates
        for _ in range(self.substeps):
            for r in robots:
                if r.moving:
                    r.plan_t += dt
                    self._drive(r, only_planned=True)
                    if not r.active:
                        r.moving = False
            self._apply_drag()
            self._apply_foot_friction()
            p.stepSimulation(physicsClientId=c)
            for r in robots:
                states = get_states(r.body, _ALL_JOINTS, physicsClientId=c)
                r.work += dt * sum([abs(s[1] * s[3]) for s in states])     # |v * F| dt
        rays = self._rays(robots)
        was_fallen = [r.fallen for r in robots]
        for r, ray in zip(robots, rays):
            r.readings = self._read(r, ray)
        self._tick += 1
        self._events(robots, was_fallen)
        return {r.name: r.readings for r in robots}

    # ------------------------------------------------------------ per-tick events
    def _events(self, robots: list[_Robot], was_fallen: list[bool]) -> None:
        """After a tick's physics and readings: falls, fall resets, food (module docstring,
        "Falls" and "Food"); adds their readings."""
        tick, after = self._tick, self.spec.falls.reset_after_ticks
        fell, reset = [], []
        for r, was in zip(robots, was_fallen):
            f = r.fallen and not was
            if f:
                r.fall_tick = tick
                r.falls_total += 1
            fell.append(f)
            reset.append(r.reset_mark)
            r.reset_mark = False
        back = [r for r in robots if after is not None and r.fallen and tick - r.fall_tick >= after]
        if back:
            exact = len(self._robots) == 1
            if exact:   # the only robot: restore the whole state saved at construction
                p.restoreState(self._state, physicsClientId=self.client)
            for r in back:
                self._restore_robot(r, body=not exact)
                reset[robots.index(r)] = True
            if exact and self.food is not None:
                self.food.place_markers()
        eaten = [0] * len(robots)
        if self.food is not None:
            centres = [(r.readings["pose"][0], r.readings["pose"][1]) for r in robots]
            eaten = self.food.eat(centres, tick)
            self.food.respawn(centres, tick)
        for k, r in enumerate(robots):
            r.food_total += eaten[k]
            self._add_events(r, r.readings, eaten=eaten[k], fell=fell[k], reset=reset[k],
                             ate=self.food.eaten_now[k] if self.food is not None else ())

    def _add_events(self, r: _Robot, readings: dict, eaten: int, fell: bool, reset: bool, ate=()) -> None:
        """The food smell and the food / fall readings of ``r`` (in place)."""
        x, y, yaw = readings["pose"][0], readings["pose"][1], readings["pose"][5]
        near = self.food.nearest(x, y) if self.food is not None else None
        if near is None:
            bearing, dist = 0.0, S.NO_FOOD_DISTANCE
        else:
            bearing, dist = S.wrap_angle(math.atan2(near[1], near[0]) - yaw), near[2]
        readings.update({
            "food_bearing": float(bearing), "food_distance": float(dist), "food_eaten": int(eaten),
            "food_eaten_total": int(r.food_total), "fell": bool(fell), "reset": bool(reset),
            "falls_total": int(r.falls_total),
        })
        if self.food is not None:
            self._add_item_readings(readings, x, y, yaw, ate)

    def _add_item_readings(self, readings: dict, x: float, y: float, yaw: float, ate) -> None:
        """Per food item (the world file's order): ``food_items`` [bearing, distance, present]
        to its place, and ``food_eaten_items``, the items ``r`` ate this tick (for levels that
        tell food items apart, e.g. a collective's patches)."""
        readings["food_items"] = [[float(S.wrap_angle(math.atan2(dy, dx) - yaw)), float(math.hypot(dx, dy)), bool(ok)]
                                  for dx, dy, ok in self.food.places(x, y)]
        readings["food_eaten_items"] = [int(i) for i in ate]

    def food_items(self) -> list[tuple[float, float] | None]:
        """Per food item of the world file: its (x, y) if present, None while eaten."""
        self._check_open()
        return self.food.items() if self.food is not None else []

    @property
    def tick(self) -> int:
        """Ticks stepped since construction or the last full :meth:`reset`."""
        return self._tick

    def readings(self, robot: str) -> dict:
        """A copy of the current readings of ``robot`` (after the last tick or reset)."""
        self._check_open()
        return copy.deepcopy(self._robot(robot).readings)

    def reset(self, robot: str | None = None, mark: bool = False) -> None:
        """Put all robots (``robot=None``) or one back to its settled start pose.

        Resetting all (or the only robot) restores the whole simulation state saved after
        construction, food and :attr:`tick` included, so the run that follows repeats a
        fresh Simulation's exactly (with ``foot_contact = "anchor"`` closely, about 1e-10 m
        at first: that friction reads Bullet's contact cache, which the saved state lacks).
        Resetting one of several robots restores its body and joints only (the others are
        untouched, the world is not stepped, the food stays as it is); PyBullet's cached
        contacts of that robot are not restored, so its run afterwards matches a fresh one
        closely but not bit for bit. A reset robot's ``food_eaten_total`` and
        ``falls_total`` restart from 0.
        Faults persist across resets; clear them with :meth:`set_fault`.
        ``mark=True``: the readings of the next tick say ``reset = True`` (for a caller
        that resets between a tick's readings and its step, as the bus world does).
        """
        self._check_open()
        if robot is not None:
            self._robot(robot)
            if len(self._robots) == 1:
                robot = None   # the exact path: nothing else to preserve
        targets = list(self._robots.values()) if robot is None else [self._robot(robot)]
        if robot is None:
            p.restoreState(self._state, physicsClientId=self.client)
            self._tick = 0
            if self.food is not None:
                self.food.restore(self._food_snapshot)
        for r in targets:
            self._restore_robot(r, body=robot is not None)
            r.falls_total = r.food_total = 0
            r.reset_mark = bool(mark)
            self._add_events(r, r.readings, eaten=0, fell=False, reset=False)

    def _restore_robot(self, r: _Robot, body: bool) -> None:
        """``r``'s settled start state; ``body=False`` when restoreState has already put
        its body and joints back. Its readings become the settled start readings."""
        pos, orn, lin, ang, js, ht, vt, gref = r.snapshot
        if body:
            p.resetBasePositionAndOrientation(r.body, pos, orn, physicsClientId=self.client)
            p.resetBaseVelocity(r.body, lin, ang, physicsClientId=self.client)
            for j, (q, qd) in zip(_ALL_JOINTS, js):
                p.resetJointState(r.body, j, q, qd, physicsClientId=self.client)
        r.h_target, r.v_target, r.ground_ref = list(ht), list(vt), gref
        r.plan, r.plan_t, r.moving, r.active = {}, 0.0, False, set()
        r.fallen = False
        r.fall_tick = None
        r.work = 0.0
        r.foot_factor = [None] * N_LEGS  # force a friction refresh
        if r.friction is not None:
            r.friction.restore(r.friction_snapshot)
        self._update_substance(r)
        self._send_motors(r)
        r.readings = copy.deepcopy(r.snapshot_readings)
        r.readings["faults"] = self._faults(r)

    def set_fault(self, robot: str, leg: int, direction: str, disabled: bool) -> None:
        """Disable (``disabled=True``) or restore one actuator: ``direction`` "v" or "h"."""
        self._check_open()
        r = self._robot(robot)
        if isinstance(leg, bool) or not isinstance(leg, int | np.integer) or not 0 <= leg < N_LEGS:
            raise ValueError(f"leg must be an integer 0..{N_LEGS - 1}, got {leg!r}")
        leg = int(leg)
        if direction not in ("v", "h"):
            raise ValueError(f"direction must be 'v' or 'h', got {direction!r}")
        if not isinstance(disabled, bool | np.bool_):
            raise ValueError(f"disabled must be a bool, got {disabled!r}")
        key = (leg, direction)
        joint = v_joint(leg) if direction == "v" else h_joint(leg)
        c, pr = self.client, self.params
        if disabled and key not in r.disabled:
            r.disabled.add(key)
            p.changeDynamics(r.body, joint, jointDamping=pr.fault_damping, physicsClientId=c)
        elif not disabled and key in r.disabled:
            r.disabled.discard(key)
            p.changeDynamics(r.body, joint, jointDamping=0.0, physicsClientId=c)
            q = p.getJointState(r.body, joint, physicsClientId=c)[0]
            if direction == "v":
                r.v_target[leg] = pr.v_limit if q >= 0 else -pr.v_limit
            else:
                r.h_target[leg] = pr.h_limit if q >= 0 else -pr.h_limit
        if direction == "h" and self._no_traction and r.friction is None:
            self._set_bullet_foot_friction(r, leg)  # the anchor model reads it every substep
        self._send_motors(r)
        r.readings = dict(r.readings, faults=self._faults(r))

    def render(self, robot: str, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB image (uint8, height x width x 3) of ``robot`` seen from its right, above."""
        self._check_open()
        from .render import render_body
        return render_body(self.client, self._robot(robot).body, width, height)

    def close(self) -> None:
        if not getattr(self, "_closed", True):
            self._closed = True
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:  # pragma: no cover
                pass

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("simulation is closed")

    # ------------------------------------------------------------ sensing
    @staticmethod
    def _faults(r: _Robot) -> list:
        return [[leg, d] for leg, d in sorted(r.disabled)]

    def _rays(self, robots: list[_Robot]):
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

    def _read(self, r: _Robot, ray) -> dict:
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
        js = p.getJointStates(r.body, _ALL_JOINTS, physicsClientId=c)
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

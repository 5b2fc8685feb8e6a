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

Speed (``python -m deploy.bench.physics``: best of 3 x 300 ticks of the forward gait, on a 2-core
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

from .actuation import Actuation
from .contact import FootContact
from .events import FoodAndFalls
from .food import FoodState
from .foot_friction import AnchorFriction
from .robot import ACTIONS, N_LEGS, QuadrupedParams, build_quadruped, h_joint, v_joint
from .robot_state import ALL_JOINTS, RobotState
from .sensing import Sensing
from .terrain import ROBOT_GROUP, Terrain
from .worldfile import WorldSpec


class Simulation(Actuation, FootContact, FoodAndFalls, Sensing):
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
        self._robots: dict[str, RobotState] = {}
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
    def _add_robot(self, name: str, index: int) -> RobotState:
        r = RobotState(name, index)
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

    def _capture(self, r: RobotState):
        c = self.client
        pos, orn = p.getBasePositionAndOrientation(r.body, physicsClientId=c)
        lin, ang = p.getBaseVelocity(r.body, physicsClientId=c)
        js = [(s[0], s[1]) for s in p.getJointStates(r.body, ALL_JOINTS, physicsClientId=c)]
        return pos, orn, lin, ang, js, list(r.h_target), list(r.v_target), r.ground_ref















    # ------------------------------------------------------------ API
    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(self._robots)

    def body_id(self, robot: str) -> int:
        """PyBullet body id of ``robot`` (for tools; the physics client is ``self.client``)."""
        return self._robot(robot).body

    def _robot(self, robot: str) -> RobotState:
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
                states = get_states(r.body, ALL_JOINTS, physicsClientId=c)
                r.work += dt * sum([abs(s[1] * s[3]) for s in states])     # |v * F| dt
        rays = self._rays(robots)
        was_fallen = [r.fallen for r in robots]
        for r, ray in zip(robots, rays):
            r.readings = self._read(r, ray)
        self._tick += 1
        self._events(robots, was_fallen)
        return {r.name: r.readings for r in robots}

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

    def _restore_robot(self, r: RobotState, body: bool) -> None:
        """``r``'s settled start state; ``body=False`` when restoreState has already put
        its body and joints back. Its readings become the settled start readings."""
        pos, orn, lin, ang, js, ht, vt, gref = r.snapshot
        if body:
            p.resetBasePositionAndOrientation(r.body, pos, orn, physicsClientId=self.client)
            p.resetBaseVelocity(r.body, lin, ang, physicsClientId=self.client)
            for j, (q, qd) in zip(ALL_JOINTS, js):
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




"""The world service: the physics of every robot of one world, served over the
bus in deterministic lockstep, and the clock of the whole deployment.

Per tick ``t``: publish ``sense(t)`` for each robot; wait for ``act(t)`` from
every robot whose controller (lowest level) is alive, resending ``sense(t)``
every ``resend_s`` to robots still missing (a restarted controller catches up
this way); step. A robot whose controller is gone holds still while the others
go on; with no controller alive at all the clock waits. An invalid action is
rejected and counted, and that robot holds for the tick. Faults come from the
phase schedule (applied at a phase's first tick, ``dacs_bus.lockstep.faults_at``,
as ``dacs run`` applies them) or from ``fault`` messages.

Ticks are stepped in Zenoh's receiving thread of the message that completes
them (see :class:`WorldService`); the order of ticks and their inputs is the
lockstep's, whichever thread steps.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from pathlib import Path
from dataclasses import dataclass, field

from dacs_bus import keys
from dacs_bus.codec import Act, Done, Fault, Reset, Sense
from dacs_bus.config import BusConfig
from dacs_bus.lockstep import Deadline, faults_at, phase_at
from dacs_bus.service import Service
from dacs_bus.timing import mark

from . import ACTIONS, Simulation, load_world_file

log = logging.getLogger("dacs")
HOLD = [0, 0, 0, 0]


@dataclass
class Phase:
    name: str
    ticks: int
    faults: list = field(default_factory=list)  # dicts: robot, leg, direction, disabled


@dataclass
class WorldServiceSpec:
    name: str = "world"
    robots: list = field(default_factory=lambda: ["r0"])
    controllers: dict = field(default_factory=dict)  # robot -> lowest level name (default "locomotion")
    phases: list = field(default_factory=list)  # list[Phase]
    world_file: str | None = None
    seed: int = 0
    resend_s: float = 0.5
    start_timeout_s: float = 60.0
    await_alive: list = field(default_factory=list)  # liveliness keys to see before tick 0 (besides one
    # controller at least); a robot whose controller is not alive holds still
    out_dir: str | None = None  # where world_stats.json goes (ticks, lockstep wall time, physics time)

    @property
    def ticks(self) -> int:
        return sum(p.ticks for p in self.phases)

    def phase_at(self, tick: int) -> tuple[int, Phase]:
        i = phase_at([p.ticks for p in self.phases], tick)
        return i, self.phases[i]


def validate_action(action: list, robot: str) -> None:
    if len(action) != 4:
        raise ValueError(f"robot {robot}: action needs 4 leg commands, got {len(action)}")
    for i, a in enumerate(action):
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"robot {robot}: leg {i} command {a} not in 0..{len(ACTIONS) - 1}")


class WorldService(Service):
    """The clock. Tick ``t`` is stepped in Zenoh's receiving thread of the act that
    completes it (or of the liveliness change that does), under the service lock,
    and ``sense(t+1)`` goes out from there too: no hand-off to the main thread
    between the last ``act(t)`` and the physics. The main thread starts the clock,
    resends ``sense(t)`` every ``resend_s`` while a robot is missing, and stops it."""

    def __init__(self, spec: WorldServiceSpec, bus: BusConfig, sim: Simulation | None = None):
        super().__init__(spec.name, bus, level="world")
        self.spec = spec
        if sim is None:
            world_spec = load_world_file(spec.world_file) if spec.world_file else None
            sim = Simulation(world_spec, robots=tuple(spec.robots), seed=spec.seed)
            log.info("%s: world %s (%s), robots %s", spec.name, sim.spec.name,
                     spec.world_file or "the default", ", ".join(spec.robots))
        self.sim = sim
        self.alive_controllers: set[str] = set()
        self.alive_keys: set[str] = set()
        self.pending_faults: list[Fault] = []
        self.pending_resets: set[str] = set()
        self.tick = 0
        self.acts: dict[str, list] | None = None  # the acts of tick `tick`; None while the clock is stopped
        self.finished = threading.Event()
        self._readings: dict = {}
        self._phase = 0
        self._sent = 0.0
        self._physics_s = 0.0  # wall time in Simulation.step (world_stats.json: the bus's share is the rest)

    def controller_key(self, robot: str) -> str:
        return keys.alive(robot, self.spec.controllers.get(robot, "locomotion"))

    def open(self) -> None:
        super().open()
        for r in self.spec.robots:
            self.publisher(keys.sense(r))
            self.subscribe(keys.act(r), Act, handler=self._on_message)
            self.subscribe(keys.fault(r), Fault, handler=self._on_message)
            self.subscribe(keys.reset(r), Reset, handler=self._on_message)
        self.watch_alive(keys.ALL_ALIVE, self._on_alive)
        self.declare_alive(keys.world_alive(self.spec.name))

    def _on_alive(self, key: str, alive: bool) -> None:
        with self.lock:
            (self.alive_keys.add if alive else self.alive_keys.discard)(key)
            for r in self.spec.robots:
                if key == self.controller_key(r):
                    if self.acts is not None and alive != (r in self.alive_controllers):  # mid-run
                        log.warning("%s: tick %d: %s's controller %s; %s", self.name, self.tick, r,
                                    "is back" if alive else "is gone (its token ended)",
                                    "it acts again" if alive else "the robot holds still")
                    (self.alive_controllers.add if alive else self.alive_controllers.discard)(r)
            if not alive and not self.stopping.is_set():
                try:
                    self._advance()  # the tick may have been waiting only for the one that died
                except Exception as e:
                    self.fail(e)

    def _await_start(self) -> bool:
        need = set(self.spec.await_alive)
        deadline = Deadline(self.spec.start_timeout_s)
        while not self.stopping.is_set():
            with self.lock:
                if need <= self.alive_keys and self.alive_controllers:
                    return True
            if deadline.expired():
                log.error("%s: services not alive after %.0fs: %s", self.name, self.spec.start_timeout_s,
                          sorted(need - self.alive_keys))
                return False
            self.stopping.wait(0.05)
        return False

    def _on_message(self, key: str, msg) -> None:
        """In Zenoh's receiving thread: file the message; step if the tick is complete."""
        if isinstance(msg, Act):
            mark("world.act_in", msg.tick)
        with self.lock:
            if self.stopping.is_set():
                return
            try:
                self._handle(key, msg)
                self._advance()
            except Exception as e:
                self.fail(e)

    def _handle(self, key: str, msg) -> None:
        acts = self.acts
        if isinstance(msg, Act):
            if acts is None or msg.tick != self.tick:
                return  # stale or early: the lockstep resends what is needed
            try:
                if msg.robot != keys.parse(key).robot:
                    raise ValueError(f"robot field {msg.robot!r} does not match key")
                validate_action(msg.action, msg.robot)
                acts[msg.robot] = list(msg.action)
            except ValueError as e:
                self.reject(key, f"invalid action for tick {msg.tick}: {e}; robot holds")
                acts[keys.parse(key).robot] = list(HOLD)
        elif isinstance(msg, Fault):
            self.pending_faults.append((keys.parse(key).robot, msg))
        elif isinstance(msg, Reset):
            self.pending_resets.add(keys.parse(key).robot)

    def _missing(self) -> list[str]:
        return [r for r in self.spec.robots if r not in self.acts and r in self.alive_controllers]

    def _advance(self) -> None:
        """Step once every robot whose controller is alive has acted (call with the lock).
        With no controller alive and no act in, the clock waits."""
        while self.acts is not None and not self._missing() and (self.acts or self.alive_controllers):
            self._step()

    def _publish_sense(self, robot: str, phase: int, readings: dict, resend: bool = False) -> None:
        self.publish(keys.sense(robot), Sense(tick=self.tick, robot=robot, phase=phase, readings=readings,
                                              resend=resend))

    def _apply_pending(self) -> None:
        for robot, f in self.pending_faults:
            self.sim.set_fault(robot, f.leg, f.direction, f.disabled)
            log.info("%s: tick %d: %s leg %d %s actuator %s", self.name, self.tick, robot, f.leg, f.direction,
                     "disabled" if f.disabled else "restored")
        self.pending_faults.clear()
        for robot in self.pending_resets:
            self.sim.reset(robot, mark=True)  # the levels learn nothing across it
        self.pending_resets.clear()

    def _begin_tick(self) -> None:
        """The phase's faults at its first tick, then ``sense(tick)`` for every robot."""
        spec = self.spec
        phase, p = spec.phase_at(self.tick)
        for f in faults_at(spec.phases, self.tick):  # the schedule ``dacs run`` applies too
            self.sim.set_fault(f["robot"], f["leg"], f["direction"], f["disabled"])
            log.info("%s: phase %s from tick %d: fault %s", self.name, p.name, self.tick, f)
        self._phase = phase
        self.acts = {}
        for r in spec.robots:
            self._publish_sense(r, phase, self._readings[r])
        self._sent = time.monotonic()
        mark("world.sense_out", self.tick)

    def _step(self) -> None:
        acts, self.acts = self.acts, None
        self._apply_pending()  # faults / resets that came in meanwhile
        mark("world.physics_start", self.tick)
        t0 = time.perf_counter()
        self._readings = self.sim.step(acts)
        self._physics_s += time.perf_counter() - t0
        mark("world.physics_end", self.tick)
        self.tick += 1
        self.health.ticks = self.tick
        if self.tick >= self.spec.ticks:
            self.finished.set()
        else:
            self._begin_tick()

    def _resend(self) -> None:
        """While a robot is missing: ``sense(tick)`` again every ``resend_s`` (call with the lock)."""
        if self.acts is None or time.monotonic() - self._sent <= self.spec.resend_s:
            return
        for r in self._missing() or self.spec.robots:
            self._publish_sense(r, self._phase, self._readings[r], resend=True)
        self._sent = time.monotonic()

    def main(self) -> int:
        if not self._await_start():
            self.check_failure()
            return 0 if self.stopping.is_set() else 2
        spec = self.spec
        t_start = time.monotonic()
        with self.lock:
            self._readings = {r: self.sim.readings(r) for r in spec.robots}
            if spec.ticks > 0:
                self._begin_tick()
            else:
                self.finished.set()
        while not self.stopping.is_set() and not self.finished.wait(0.02):
            with self.lock:
                if self.stopping.is_set():
                    break
                self._advance()  # e.g. a controller that was alive is gone
                self._resend()
        with self.lock:
            self.acts = None  # the clock stops: no handler steps after this
        wall = time.monotonic() - t_start
        self.check_failure()
        if spec.out_dir:
            stats = {"ticks": self.tick, "lockstep_wall_s": round(wall, 3), "physics_s": round(self._physics_s, 3),
                     "ticks_per_s": round(self.tick / wall, 1) if wall > 0 else None,
                     "finished": self.tick >= spec.ticks, "rejects": self.health.snapshot()["rejects_total"]}
            Path(spec.out_dir).mkdir(parents=True, exist_ok=True)
            (Path(spec.out_dir) / "world_stats.json").write_text(json.dumps(stats) + "\n")
        if self.tick >= spec.ticks:
            self.publish(keys.world_done(spec.name), Done(tick=self.tick, status=0))
            log.info("%s: finished %d ticks in %.2fs", self.name, self.tick, wall)
        return 0

    def on_stop(self) -> None:
        with self.lock:  # waits for a tick being stepped in Zenoh's thread; none starts after
            self.stopping.set()
            self.acts = None
            self.sim.close()

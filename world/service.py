"""The world service: the physics of every robot of one world, served over the
bus in deterministic lockstep, and the clock of the whole deployment.

Per tick ``t``: publish ``sense(t)`` for each robot; wait for ``act(t)`` from
every robot whose controller (lowest level) is alive, resending ``sense(t)``
every ``resend_s`` to robots still missing (a restarted controller catches up
this way); step. A robot whose controller is gone holds still while the others
go on; with no controller alive at all the clock waits. An invalid action is
rejected and counted, and that robot holds for the tick. Faults come from the
phase schedule (applied at a phase's first tick) or from ``fault`` messages.
"""
from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from dataclasses import dataclass, field

from dacs_bus import keys
from dacs_bus.codec import Act, Done, Fault, Reset, Sense
from dacs_bus.config import BusConfig
from dacs_bus.lockstep import Deadline, phase_at
from dacs_bus.service import Service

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
    out_dir: str | None = None  # where world_stats.json goes (ticks, lockstep wall time)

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
    def __init__(self, spec: WorldServiceSpec, bus: BusConfig, sim: Simulation | None = None):
        super().__init__(spec.name, bus, level="world")
        self.spec = spec
        if sim is None:
            world_spec = load_world_file(spec.world_file) if spec.world_file else None
            sim = Simulation(world_spec, robots=tuple(spec.robots), seed=spec.seed)
        self.sim = sim
        self.alive_controllers: set[str] = set()
        self.alive_keys: set[str] = set()
        self.pending_faults: list[Fault] = []
        self.pending_resets: set[str] = set()
        self.tick = 0

    def controller_key(self, robot: str) -> str:
        return keys.alive(robot, self.spec.controllers.get(robot, "locomotion"))

    def open(self) -> None:
        super().open()
        for r in self.spec.robots:
            self.subscribe(keys.act(r), Act)
            self.subscribe(keys.fault(r), Fault)
            self.subscribe(keys.reset(r), Reset)
            self.publisher(keys.sense(r))
        self.watch_alive(keys.ALL_ALIVE, self._on_alive)
        self.declare_alive(keys.world_alive(self.spec.name))

    def _on_alive(self, key: str, alive: bool) -> None:
        (self.alive_keys.add if alive else self.alive_keys.discard)(key)
        for r in self.spec.robots:
            if key == self.controller_key(r):
                (self.alive_controllers.add if alive else self.alive_controllers.discard)(r)

    def _await_start(self) -> bool:
        need = set(self.spec.await_alive)
        deadline = Deadline(self.spec.start_timeout_s)
        while not self.stopping.is_set():
            if need <= self.alive_keys and self.alive_controllers:
                return True
            if deadline.expired():
                log.error("%s: services not alive after %.0fs: %s", self.name, self.spec.start_timeout_s,
                          sorted(need - self.alive_keys))
                return False
            self._handle(self.poll(0.05), None)
        return False

    def _handle(self, item, acts: dict | None) -> None:
        if item is None:
            return
        key, msg = item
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
            self.sim.reset(robot)
        self.pending_resets.clear()

    def main(self) -> int:
        if not self._await_start():
            return 0 if self.stopping.is_set() else 2
        spec = self.spec
        readings = {r: self.sim.readings(r) for r in spec.robots}
        last_phase = -1
        t_start = time.monotonic()
        while self.tick < spec.ticks and not self.stopping.is_set():
            phase, p = spec.phase_at(self.tick)
            if phase != last_phase:
                for f in p.faults:
                    self.sim.set_fault(f["robot"], f["leg"], f["direction"], f["disabled"])
                    log.info("%s: phase %s from tick %d: fault %s", self.name, p.name, self.tick, f)
                last_phase = phase
            for r in spec.robots:
                self._publish_sense(r, phase, readings[r])
            acts: dict[str, list] = {}
            sent = time.monotonic()
            while not self.stopping.is_set():
                missing = [r for r in spec.robots if r not in acts and r in self.alive_controllers]
                if not missing and (acts or self.alive_controllers):
                    break
                self._handle(self.poll(0.02), acts)
                if time.monotonic() - sent > spec.resend_s:
                    for r in missing or spec.robots:
                        self._publish_sense(r, phase, readings[r], resend=True)
                    sent = time.monotonic()
            if self.stopping.is_set():
                break
            while (item := self.poll(0)) is not None:  # faults / resets that came in meanwhile
                self._handle(item, None)
            self._apply_pending()
            readings = self.sim.step(acts)
            self.tick += 1
            self.health.ticks = self.tick
        wall = time.monotonic() - t_start
        if spec.out_dir:
            stats = {"ticks": self.tick, "lockstep_wall_s": round(wall, 3),
                     "ticks_per_s": round(self.tick / wall, 1) if wall > 0 else None,
                     "finished": self.tick >= spec.ticks, "rejects": self.health.snapshot()["rejects_total"]}
            Path(spec.out_dir).mkdir(parents=True, exist_ok=True)
            (Path(spec.out_dir) / "world_stats.json").write_text(json.dumps(stats) + "\n")
        if self.tick >= spec.ticks:
            self.publish(keys.world_done(spec.name), Done(tick=self.tick, status=0))
            log.info("%s: finished %d ticks in %.2fs", self.name, self.tick, wall)
        return 0

    def on_stop(self) -> None:
        self.sim.close()

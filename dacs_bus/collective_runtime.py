"""The lockstep of a level above several robots (a ``[[collective]]`` of a deployment), in
one process (``dacs run``) and on the bus (``dacs up``): the runtime beside
:mod:`dacs_bus.level_runtime` for a plugin whose inputs are :class:`~dacs_bus.plugin.TeamSense`
(``services.collective.level`` is one).

Tick t of the level needs ``sense(t)`` of every robot it commands, nothing else; it then
sends each robot's drive a ``cmd(t)`` (``dacs/<robot>/<drive>/cmd``): the command in force
at the drive from t+1 and the judgement of the drive's transition into t (none: the drive
is fixed). The drive's own lockstep (``dacs_bus.stepper``) waits for it like for any level
above, so the collective is one more level of every robot's chain, deterministic for a
seed and the same in one process or many. Being the top, it learns nothing and writes its
trace row at once (``trace/_collective.<name>.csv``; checkpoints ``_collective.<name>.ckpt``).

The one input that is not the lockstep's is which robots' processes are gone: on the bus,
a robot whose level's liveliness token was seen and then lost (the world then holds that
robot still), until it is back. In one process nothing dies.

Keys: ``dacs/_collective/<name>/alive`` (liveliness), ``.../telemetry`` (its trace rows).
"""
from __future__ import annotations

import logging
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from . import keys
from .codec import Cmd, Sense, Telemetry, encode
from .config import BusConfig
from .level_core import LevelCore
from .plugin import LevelInputs, TeamSense, build_plugin
from .service import Service
from .stepper import REJECTABLE, readings_of

log = logging.getLogger("dacs")
ROBOT_CHUNK = "_collective"  # the reserved robot chunk of its keys and files


def service_name(name: str) -> str:
    """The process's name (logs, health): ``collective.<name>``."""
    return f"collective.{keys.check_name('collective', name)}"


@dataclass(frozen=True)
class TeamStepped:
    tick: int
    cmds: dict  # robot -> Cmd for its drive
    row: dict
    rejected: str | None = None


class CollectiveStepper:
    """The lockstep of a collective level over ``robots``: messages in, messages out."""

    def __init__(self, core: LevelCore, robots: list[str], reject_inputs: bool = False):
        self.core, self.robots, self.reject_inputs = core, list(robots), reject_inputs
        self.inbox: dict[int, dict[str, Sense]] = {}
        self.done_tick = -1 if core.last_tick is None else core.last_tick
        self.sent: list[TeamStepped] = []  # the last two ticks (a drive that restarted asks again)

    def put(self, sense: Sense) -> bool:
        """File a robot's sense; False for a tick already done or a robot not ours."""
        if sense.tick <= self.done_tick or sense.robot not in self.robots:
            return False
        self.inbox.setdefault(sense.tick, {})[sense.robot] = sense
        return True

    def next_tick(self) -> int | None:
        """The first tick with every robot's sense in (older incomplete ones are dropped
        once a later one is complete: after a restart the world is ahead)."""
        full = [t for t, by in self.inbox.items() if len(by) == len(self.robots)]
        return min(full) if full else None

    def advance(self, gone: frozenset = frozenset()) -> TeamStepped | None:
        t = self.next_tick()
        if t is None:
            return None
        senses = self.inbox[t]
        for k in [k for k in self.inbox if k <= t]:
            del self.inbox[k]
        phase = senses[self.robots[0]].phase
        try:
            team = TeamSense({r: readings_of(senses[r]) for r in self.robots}, frozenset(gone))
            self.core.tick(LevelInputs(tick=t, phase=phase, sense=team))
            row = self.core.finish(None)
            commands = self.core.plugin_commands()
            rejected = None
        except REJECTABLE as e:
            if not self.reject_inputs:
                raise
            self.core.skip(t, phase)
            row, commands = {}, [self.sent[-1].cmds[r].command if self.sent else 0 for r in self.robots]
            rejected = f"inputs of tick {t} rejected: {type(e).__name__}: {e}"
        self.done_tick = t
        st = TeamStepped(t, {r: Cmd(tick=t, command=int(c), r_g=0.0, performed=False)
                             for r, c in zip(self.robots, commands)}, row, rejected)
        self.sent = self.sent[-1:] + [st]
        return st

    def close(self) -> None:
        self.core.close()


class TeamCore(LevelCore):
    """A :class:`LevelCore` that keeps the last outputs (the per-robot commands)."""

    def tick(self, inputs):
        self._out = super().tick(inputs)
        return self._out

    def plugin_commands(self) -> list[int]:
        return list(self._out.action)


def build_collective(decl, out: str | Path | None, checkpoint_every: int, seed: int,
                     reject_inputs: bool = False) -> CollectiveStepper:
    """The stepper of a deployment's collective (``deploy.run.deployment.CollectiveDecl``)."""
    plugin = build_plugin(decl.plugin, {**decl.params, "robots": list(decl.robots)}, seed)
    core = TeamCore(plugin, ROBOT_CHUNK, decl.name, out, checkpoint_every)
    return CollectiveStepper(core, decl.robots, reject_inputs=reject_inputs)


def step_inproc(stepper: CollectiveStepper, tick: int, phase: int, readings: dict) -> dict:
    """``dacs run``: the collective's tick on every robot's readings; its cmds per robot."""
    for r in stepper.robots:
        stepper.put(Sense(tick=tick, robot=r, phase=phase, readings=readings[r]))
    st = stepper.advance()
    if st is None or st.tick != tick:
        raise RuntimeError(f"collective {stepper.core.level}: tick {tick} not stepped")
    return st.cmds


# ---------------------------------------------------------------- on the bus

@dataclass
class CollectiveSpec:
    name: str
    plugin: str
    robots: list
    below: str  # the level of each robot it commands (its top: the drive)
    levels: dict = field(default_factory=dict)  # robot -> its level names (whose liveliness it watches)
    params: dict = field(default_factory=dict)
    seed: int = 0
    out_dir: str | None = None
    checkpoint_every: int = 1000
    telemetry_every: int = 1


class CollectiveService(Service):
    """A collective level on the bus (see the module docstring)."""

    def __init__(self, spec: CollectiveSpec, bus: BusConfig):
        super().__init__(service_name(spec.name), bus, robot=ROBOT_CHUNK, level=spec.name)
        self.spec = spec
        self.stepper = build_collective(spec, spec.out_dir, spec.checkpoint_every, spec.seed, reject_inputs=True)
        self.seen: dict[str, set] = {r: set() for r in spec.robots}  # level alive keys seen
        self.alive: dict[str, set] = {r: set() for r in spec.robots}
        self._watch = {keys.alive(r, lv): r for r in spec.robots for lv in spec.levels.get(r, ())}

    def open(self) -> None:
        super().open()
        s = self.spec
        self.pubs = {r: self.publisher(keys.cmd(r, s.below)) for r in s.robots}
        self.pub_tel = self.publisher(keys.collective(s.name, "telemetry"), control=False)
        self.watch_alive(keys.ALL_ALIVE, self._on_alive)
        for r in s.robots:
            self.subscribe(keys.sense(r), Sense, handler=self._on_sense)
        self.declare_alive(keys.collective(s.name, "alive"))

    def gone(self) -> frozenset:
        return frozenset(r for r in self.spec.robots if self.seen[r] - self.alive[r])

    def _on_alive(self, key: str, alive: bool) -> None:
        r = self._watch.get(key)
        if r is None:
            return
        with self.lock:
            if alive:
                self.seen[r].add(key)
                self.alive[r].add(key)
            else:
                self.alive[r].discard(key)
            log.info("%s: %s %s", self.name, key, "alive" if alive else "gone")

    def _on_sense(self, _key: str, msg: Sense) -> None:
        with self.lock:
            if self.stopping.is_set():
                return
            try:
                st = self.stepper
                if msg.tick <= st.done_tick:  # a resend: a drive may have missed our cmds
                    for done in st.sent:
                        if msg.robot in done.cmds and done.tick >= msg.tick - 1:
                            self.pubs[msg.robot].put(encode(done.cmds[msg.robot]))
                    return
                st.put(msg)
                while (ev := st.advance(self.gone())) is not None:
                    if ev.rejected:
                        self.reject(keys.sense(msg.robot), ev.rejected)
                    else:
                        self.health.ticks += 1
                    for r, cmd in ev.cmds.items():
                        self.pubs[r].put(encode(cmd))
                    if ev.row and ev.tick % self.spec.telemetry_every == 0:
                        self.pub_tel.put(encode(Telemetry(tick=ev.tick, data=ev.row)))
            except Exception as e:
                self.fail(e)

    def main(self) -> int:
        while not self.stopping.wait(0.05):
            pass
        self.check_failure()
        return 0

    def on_stop(self) -> None:
        with self.lock:
            self.stopping.set()
            self.stepper.close()


def collective_seed(run_seed: int, name: str) -> int:
    """A collective's seed, derived like a level's (``Deployment.level_seed``)."""
    return (run_seed * 1_000_003 + zlib.crc32(f"{ROBOT_CHUNK}.{name}".encode())) % (2**32)


def build_collectives(dep, out: str | Path | None) -> list[CollectiveStepper]:
    """``dacs run``: the steppers of a deployment's ``[[collective]]`` levels."""
    return [build_collective(c, out, dep.checkpoint_every, collective_seed(dep.seed, c.name))
            for c in dep.collectives]

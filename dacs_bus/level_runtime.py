"""The generic level runtime: hosts one level plugin on the bus.

The lockstep itself is the level's :class:`~dacs_bus.stepper.LevelStepper`
(the same one ``dacs run`` and the test harness use); this module is its I/O.
Per tick ``t`` (see ``dacs_bus.plugin`` for the order) it waits for ``sense(t)``, for the command in force at t (carried by
``cmd(t-1)`` from the level above, unless it is the top) and for the level
below's ``report(t-1)`` (unless it is the bottom; after ``report_timeout_s`` it
goes on without, which only happens when the level below has just restarted).
It steps the plugin and publishes at once: the world's ``act(t)`` at the
bottom, else ``cmd(t)`` for the level below (its command for t+1 and the
judgement of its transition into t); then ``report(t)`` (needed above at
t+1). Then it waits for the above's ``cmd(t)``, whose judgement of our
transition into t the plugin learns from (the top learns at once), writes the
trace row, and publishes it as telemetry every ``telemetry_every`` ticks (each
message wakes every monitor; the supervisor's progress display needs ~1 Hz).
A ``cmd`` of a later tick while we wait means the level above skipped t (it
restarted): we learn without a judgement.

A ``sense(t)`` resend for a tick already handled is answered by republishing
the cached outputs of ticks t-1 and t, so a restarted neighbour catches up
(the level below needs ``cmd(t-1)`` for its command at t) without any level
handling a tick twice.

The tick runs in Zenoh's receiving thread of the message that completed its
inputs, under the service lock, with no thread hand-off. The main thread only
wakes every 50 ms, for the ``report_timeout_s`` wait and for shutdown. Which
thread steps does not change what is stepped: ticks go strictly in order,
each with exactly the inputs the lockstep names, so traces stay identical to
the in-process runner's.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

from . import keys
from .codec import Cmd, Report, Sense, Telemetry, encode
from .config import BusConfig
from .level_core import LevelCore
from .plugin import LevelPlugin, load_plugin_class
from .service import Service
from .stepper import Learned, LevelStepper, Stepped
from .timing import mark

log = logging.getLogger("dacs")


@dataclass
class LevelSpec:
    robot: str
    level: str
    plugin: str
    params: dict = field(default_factory=dict)
    seed: int = 0
    above: str | None = None  # level name above, None at the top
    below: str | None = None  # level name below, None at the bottom (then actions go to the world)
    out_dir: str | None = None
    checkpoint_every: int = 1000
    init_from: str | None = None  # a checkpoint to start from when there is none of its own
    telemetry_every: int = 1  # publish every n-th tick's trace row (the trace file has them all)
    report_timeout_s: float = 2.0


class LevelService(Service):
    def __init__(self, spec: LevelSpec, bus: BusConfig, plugin: LevelPlugin | None = None):
        super().__init__(f"{spec.robot}.{spec.level}", bus, robot=spec.robot, level=spec.level)
        self.spec = spec
        if plugin is None:
            plugin = load_plugin_class(spec.plugin)(spec.params, spec.seed)
        if plugin.bottom != (spec.below is None):
            raise ValueError(f"level {spec.level!r}: plugin {spec.plugin!r} has bottom={plugin.bottom} "
                             f"but below={spec.below!r}")
        self.plugin = plugin
        self.core = LevelCore(plugin, spec.robot, spec.level, spec.out_dir, spec.checkpoint_every,
                              init_from=spec.init_from)
        self.stepper = LevelStepper(self.core, above=spec.above, below=spec.below, reject_inputs=True)
        self._lock = threading.Lock()  # plugin state: the stepping thread writes, policy queries read
        self._waiting_since: float | None = None
        lv = spec.level  # the timing events' names (dacs_bus.timing), made once, not per tick
        self._ev_in = {Sense: f"{lv}.sense_in", Cmd: f"{lv}.cmd_in", Report: f"{lv}.report_in"}
        self._ev_stepped, self._ev_published, self._ev_learned = f"{lv}.stepped", f"{lv}.published", f"{lv}.learned"

    def open(self) -> None:
        super().open()
        s = self.spec
        self.k_report = keys.report(s.robot, s.level)
        self.k_down = keys.act(s.robot) if s.below is None else keys.cmd(s.robot, s.below)
        self.k_tel = keys.telemetry(s.robot, s.level)
        self.pub_down = self.publisher(self.k_down)
        self.pub_report = self.publisher(self.k_report)
        self.pub_tel = self.publisher(self.k_tel, control=False)
        self.subscribe(keys.sense(s.robot), Sense, handler=self._on_message)
        if s.above is not None:
            self.subscribe(keys.cmd(s.robot, s.level), Cmd, handler=self._on_message)
        if s.below is not None:
            self.subscribe(keys.report(s.robot, s.below), Report, handler=self._on_message)
        self.queryable(keys.policy(s.robot, s.level), self._policy)
        self.declare_alive(keys.alive(s.robot, s.level))

    def _policy(self, params: dict) -> dict:
        with self._lock:
            return self.plugin.policy(params)

    def _on_message(self, _key: str, msg) -> None:
        """In Zenoh's receiving thread: file the message, step every tick now complete."""
        mark(self._ev_in.get(type(msg), "in"), msg.tick)
        with self.lock:
            if self.stopping.is_set():
                return
            try:
                self._route(msg)
                while self._try_step():
                    pass
            except Exception as e:  # not an input rejection (handled by the stepper): a real failure
                self.fail(e)

    def main(self) -> int:
        while not self.stopping.wait(0.05):
            with self.lock:  # the report_timeout_s wait, and anything a handler left
                if self.stopping.is_set():
                    break
                while self._try_step():
                    pass
        self.check_failure()
        return 0

    def _route(self, msg) -> None:
        sent = self.stepper.sent
        if isinstance(msg, Sense) and sent and msg.tick == sent[-1].tick:
            for st in sent:  # a resend: a neighbour missed our outputs
                self._publish(st)
            return
        self.stepper.put(msg)

    def _try_step(self) -> bool:
        """Learn the stepped tick, or step the next one, if its inputs are in; return
        whether it did (call with the lock)."""
        st = self.stepper
        missing = st.missing()
        if missing is None:
            return False
        without_report = False
        if missing:
            if any(slot != "report" for slot, _ in missing):
                return False
            # only the below's report is missing: wait for it, up to report_timeout_s
            now = time.monotonic()
            self._waiting_since = self._waiting_since or now
            if now - self._waiting_since < self.spec.report_timeout_s:
                return False
            log.warning("%s: no report(%d) from %s after %.1fs; going on without", self.name, missing[0][1],
                        self.spec.below, self.spec.report_timeout_s)
            without_report = True
        with self._lock:
            ev = st.advance(without_report=without_report)
        if isinstance(ev, Stepped):
            self._waiting_since = None
            if ev.rejected:
                self.reject(keys.sense(self.spec.robot), ev.rejected)
            else:
                self.health.ticks += 1
            mark(self._ev_stepped, ev.tick)
            self._publish(ev)
            mark(self._ev_published, ev.tick)
            return True
        if isinstance(ev, Learned):
            mark(self._ev_learned, ev.tick)
            if ev.row and ev.tick % self.spec.telemetry_every == 0:
                self.pub_tel.put(encode(Telemetry(tick=ev.tick, data=ev.row)))
            return True
        return False

    def _publish(self, st: Stepped) -> None:
        # the action first: it is what the world (or the level below) is waiting for
        self.pub_down.put(encode(st.down))
        self.pub_report.put(encode(st.report))

    def on_stop(self) -> None:
        with self.lock:  # waits for a tick being stepped in Zenoh's thread; none starts after
            self.stopping.set()
            with self._lock:  # stopped before the judgement came: learn without it
                self.stepper.close()

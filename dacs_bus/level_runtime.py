"""The generic level runtime: hosts one level plugin on the bus.

Per tick ``t`` (see ``dacs_bus.plugin`` for the order and ``lockstep`` for the
inbox) it waits for ``sense(t)``, for the command in force at t (carried by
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
from .codec import Act, Cmd, Report, Sense, Telemetry, encode
from .config import BusConfig
from .level_core import LevelCore
from .lockstep import TickInbox
from .plugin import Judgement, LevelInputs, LevelOutputs, LevelPlugin, load_plugin_class
from .service import Service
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
        self.inbox_ticks = TickInbox()
        if self.core.last_tick is not None:
            self.inbox_ticks.done_tick = self.core.last_tick
        self._lock = threading.Lock()  # plugin state: the stepping thread writes, policy queries read
        self._sent: list[tuple[int, LevelOutputs]] = []  # the outputs of the last two ticks (resends)
        self._stepped: int | None = None  # a tick stepped and published, awaiting its judgement
        self._command: tuple[int, int] | None = None  # (tick of the cmd that carried it, command)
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
            except Exception as e:  # not the plugin's rejection (handled in _try_step): a real failure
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
        box = self.inbox_ticks
        if isinstance(msg, Sense):
            if self._sent and msg.tick == self._sent[-1][0]:
                for t, out in self._sent:  # a resend: a neighbour missed our outputs
                    self._publish(t, out)
                return
            box.put("sense", msg.tick, msg)
        elif isinstance(msg, Cmd):
            box.put("cmd", msg.tick, msg)
        elif isinstance(msg, Report):
            box.put("report", msg.tick, msg)

    def _next_tick(self) -> int | None:
        ticks = [t for t in self.inbox_ticks.ticks("sense") if t > self.inbox_ticks.done_tick]
        return ticks[0] if ticks else None

    def _try_step(self) -> bool:
        """Learn the stepped tick, or step the next one, if its inputs are in; return
        whether it did (call with the lock)."""
        if self._stepped is not None:
            return self._try_learn(self._stepped)
        t = self._next_tick()
        if t is None:
            return False
        s, box = self.spec, self.inbox_ticks
        if s.above is not None and t > 0 and not self._command_ready(t):
            return False
        report = None
        if s.below is not None and t > 0:
            rep = box.get("report", t - 1)
            if rep is None:
                now = time.monotonic()
                self._waiting_since = self._waiting_since or now
                if now - self._waiting_since < s.report_timeout_s:
                    return False
                log.warning("%s: no report(%d) from %s after %.1fs; going on without", self.name, t - 1,
                            s.below, s.report_timeout_s)
            else:
                report = rep.cost
        self._waiting_since = None
        sense: Sense = box.get("sense", t)
        inputs = LevelInputs(tick=t, phase=sense.phase, sense=sense.readings,
                             command=None if self._command is None else self._command[1], report_below=report)
        try:
            with self._lock:
                out = self.core.tick(inputs)
        except (ValueError, KeyError, TypeError, IndexError) as e:
            # inputs the plugin cannot use: reject them, and keep the lockstep going with
            # a safe output (hold at the bottom, the last command above)
            self.reject(keys.sense(s.robot), f"plugin rejected the inputs of tick {t}: {type(e).__name__}: {e}")
            last = self._sent[-1][1].action if self._sent and s.below is not None else 0
            self.core.skip(inputs)
            out = LevelOutputs(action=[0, 0, 0, 0] if s.below is None else last)
        else:
            self.health.ticks += 1
        self._sent = [x for x in self._sent if x[0] == t - 1] + [(t, out)]
        self._stepped = t
        mark(self._ev_stepped, t)
        self._publish(t, out)
        mark(self._ev_published, t)
        return True

    def _command_ready(self, t: int) -> bool:
        """Whether the command in force at tick ``t`` is known: from ``cmd(t-1)``, or,
        when a later cmd is in instead (the above skipped t-1), from that one."""
        if self._command is not None and self._command[0] == t - 1:
            return True
        box = self.inbox_ticks
        cmd = box.get("cmd", t - 1)
        if cmd is not None:
            self._command = (t - 1, cmd.command)
            return True
        later = [k for k in box.ticks("cmd") if k >= t]
        if not later:
            return False
        # the above skipped t-1 (it restarted, or we did and missed it): its next command
        self._command = (t - 1, box.get("cmd", later[0]).command)
        log.info("%s: no cmd(%d) from %s; going on with the command of its cmd(%d)", self.name, t - 1,
                 self.spec.above, later[0])
        return True

    def _try_learn(self, t: int) -> bool:
        s, box = self.spec, self.inbox_ticks
        judgement = None
        if s.above is not None:
            cmd: Cmd | None = box.get("cmd", t)
            if cmd is not None:
                judgement = Judgement(r_g=cmd.r_g, performed=cmd.performed, verdicts=tuple(cmd.verdicts))
                self._command = (t, cmd.command)
            elif any(k > t for k in box.ticks("cmd")):
                log.warning("%s: no judgement of tick %d from %s (it skipped the tick); learning without",
                            self.name, t, s.above)
            else:
                return False
        with self._lock:
            row = self.core.finish(judgement) if self.core.pending else {}
        mark(self._ev_learned, t)
        self._stepped = None
        box.finish(t)
        if row and t % s.telemetry_every == 0:
            self.pub_tel.put(encode(Telemetry(tick=t, data=row)))
        return True

    def _publish(self, t: int, out: LevelOutputs) -> None:
        s = self.spec
        # the action first: it is what the world (or the level below) is waiting for
        if s.below is None:
            self.pub_down.put(encode(Act(tick=t, robot=s.robot, action=[int(a) for a in out.action])))
        else:
            self.pub_down.put(encode(Cmd(tick=t, command=int(out.action), r_g=float(out.r_g_below),
                                         performed=bool(out.performed_below),
                                         verdicts=[bool(v) for v in out.verdicts_below])))
        self.pub_report.put(encode(Report(tick=t, cost=float(out.report))))

    def on_stop(self) -> None:
        with self.lock:  # waits for a tick being stepped in Zenoh's thread; none starts after
            self.stopping.set()
            with self._lock:
                if self.core.pending:  # stopped before the judgement came: learn without it
                    self.core.finish(None)
                self.core.close()

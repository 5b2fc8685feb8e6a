"""The generic level runtime: hosts one level plugin on the bus.

Per tick ``t`` (see ``lockstep``) it waits for ``sense(t)``, for ``cmd(t)``
from the level above (unless it is the top) and for the level below's
``report(t-1)`` (unless it is the bottom; after ``report_timeout_s`` it goes
on without, which only happens when the level below has just restarted), then
steps the plugin and publishes, in this order: the command for the level
below (``cmd(t)``, with r_g) or, at the bottom, the world's ``act(t)``; its
``report(t)`` (needed by the level above only at tick t+1, after the world
has stepped); telemetry.

A ``sense(t)`` resend for a tick already handled is answered by republishing
the cached outputs, so a restarted neighbour catches up without any level
handling a tick twice.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

from . import keys
from .codec import Act, Cmd, Report, Sense, Telemetry
from .config import BusConfig
from .level_core import LevelCore
from .lockstep import TickInbox
from .plugin import LevelInputs, LevelOutputs, LevelPlugin, load_plugin_class
from .service import Service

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
        self.core = LevelCore(plugin, spec.robot, spec.level, spec.out_dir, spec.checkpoint_every)
        self.inbox_ticks = TickInbox()
        if self.core.last_tick is not None:
            self.inbox_ticks.done_tick = self.core.last_tick
        self._lock = threading.Lock()  # plugin state: main thread steps, queries read
        self._last: tuple[int, LevelOutputs] | None = None
        self._waiting_since: float | None = None

    def open(self) -> None:
        super().open()
        s = self.spec
        self.subscribe(keys.sense(s.robot), Sense)
        if s.above is not None:
            self.subscribe(keys.cmd(s.robot, s.level), Cmd)
        if s.below is not None:
            self.subscribe(keys.report(s.robot, s.below), Report)
        self.k_report = keys.report(s.robot, s.level)
        self.k_down = keys.act(s.robot) if s.below is None else keys.cmd(s.robot, s.below)
        self.k_tel = keys.telemetry(s.robot, s.level)
        for k in (self.k_report, self.k_down):
            self.publisher(k)
        self.queryable(keys.policy(s.robot, s.level), self._policy)
        self.declare_alive(keys.alive(s.robot, s.level))

    def _policy(self, params: dict) -> dict:
        with self._lock:
            return self.plugin.policy(params)

    def main(self) -> int:
        while not self.stopping.is_set():
            item = self.poll(0.05)
            if item is not None:
                self._route(item[1])
            self._try_step()
        return 0

    def _route(self, msg) -> None:
        box = self.inbox_ticks
        if isinstance(msg, Sense):
            if self._last is not None and msg.tick == self._last[0]:
                self._publish(*self._last)  # a resend: a neighbour missed our outputs
                return
            box.put("sense", msg.tick, msg)
        elif isinstance(msg, Cmd):
            box.put("cmd", msg.tick, msg)
        elif isinstance(msg, Report):
            box.put("report", msg.tick, msg)

    def _next_tick(self) -> int | None:
        ticks = [t for t in self.inbox_ticks.ticks("sense") if t > self.inbox_ticks.done_tick]
        return ticks[0] if ticks else None

    def _try_step(self) -> None:
        t = self._next_tick()
        if t is None:
            return
        s, box = self.spec, self.inbox_ticks
        if s.above is not None and not box.has("cmd", t):
            return
        report = None
        if s.below is not None and t > 0:
            rep = box.get("report", t - 1)
            if rep is None:
                now = time.monotonic()
                self._waiting_since = self._waiting_since or now
                if now - self._waiting_since < s.report_timeout_s:
                    return
                log.warning("%s: no report(%d) from %s after %.1fs; going on without", self.name, t - 1,
                            s.below, s.report_timeout_s)
            else:
                report = rep.cost
        self._waiting_since = None
        sense: Sense = box.get("sense", t)
        cmd: Cmd | None = box.get("cmd", t)
        inputs = LevelInputs(tick=t, phase=sense.phase, sense=sense.readings,
                             command=None if cmd is None else cmd.command,
                             r_g=0.0 if cmd is None else cmd.r_g,
                             performed=False if cmd is None else cmd.performed,
                             report_below=report, verdicts=() if cmd is None else tuple(cmd.verdicts))
        try:
            with self._lock:
                out = self.core.tick(inputs)
        except (ValueError, KeyError, TypeError, IndexError) as e:
            # inputs the plugin cannot use: reject them, and keep the lockstep going with
            # a safe output (hold at the bottom, the last command above)
            self.reject(keys.sense(s.robot), f"plugin rejected the inputs of tick {t}: {type(e).__name__}: {e}")
            last = self._last[1].action if self._last is not None and s.below is not None else 0
            out = LevelOutputs(action=[0, 0, 0, 0] if s.below is None else last)
            box.finish(t)
            self._last = (t, out)
            self._publish(t, out)
            return
        box.finish(t)
        self.health.ticks += 1
        self._last = (t, out)
        self._publish(t, out)
        with self._lock:
            self.core.finish(inputs)

    def _publish(self, t: int, out: LevelOutputs) -> None:
        s = self.spec
        # the action first: it is what the world (or the level below) is waiting for
        if s.below is None:
            self.publish(self.k_down, Act(tick=t, robot=s.robot, action=[int(a) for a in out.action]))
        else:
            self.publish(self.k_down, Cmd(tick=t, command=int(out.action), r_g=float(out.r_g_below),
                                          performed=bool(out.performed_below),
                                          verdicts=[bool(v) for v in out.verdicts_below]))
        self.publish(self.k_report, Report(tick=t, cost=float(out.report)))
        if out.telemetry:
            self.publish(self.k_tel, Telemetry(tick=t, data=out.telemetry), control=False)

    def on_stop(self) -> None:
        with self._lock:
            self.core.close()

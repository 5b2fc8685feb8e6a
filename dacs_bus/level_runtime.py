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

The tick runs in Zenoh's receiving thread of the message that completed its
inputs, under the service lock: the input that arrives last (``cmd(t)`` at
the bottom, ``sense(t)`` at the top) is stepped on and answered with no
thread hand-off. The main thread only wakes every 50 ms, for the
``report_timeout_s`` wait and for shutdown. Which thread steps does not change
what is stepped: ticks go strictly in order, each with exactly the inputs the
lockstep names, so traces stay identical to the in-process runner's.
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
        self._lock = threading.Lock()  # plugin state: the stepping thread writes, policy queries read
        self._last: tuple[int, LevelOutputs] | None = None
        self._waiting_since: float | None = None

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

    def _try_step(self) -> bool:
        """Step tick ``t`` if its inputs are in; return whether it did (call with the lock)."""
        t = self._next_tick()
        if t is None:
            return False
        s, box = self.spec, self.inbox_ticks
        if s.above is not None and not box.has("cmd", t):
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
            return True
        box.finish(t)
        self.health.ticks += 1
        self._last = (t, out)
        self._publish(t, out)
        with self._lock:
            self.core.finish(inputs)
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
        if out.telemetry:
            self.pub_tel.put(encode(Telemetry(tick=t, data=out.telemetry)))

    def on_stop(self) -> None:
        with self.lock:  # waits for a tick being stepped in Zenoh's thread; none starts after
            self.stopping.set()
            with self._lock:
                self.core.close()

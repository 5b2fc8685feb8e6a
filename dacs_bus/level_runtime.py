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

Sharing (``share_every``, ``share_peers``): the level publishes its ``Share``
on ``dacs/<robot>/<level>/share`` at the end of each exchange tick and steps
the next tick once it has every peer's. It does not wait for a peer whose
liveliness token went away (a dead peer: the exchange goes on without it),
nor, after ``share_timeout_s``, for one that is alive but did not share that
tick (it restarted after it); a run with no failure waits for every peer, so
its traces stay the in-process runner's.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

from . import keys
from .codec import Cmd, Report, Sense, Share, Telemetry, encode
from .config import BusConfig
from .level_core import LevelCore
from .plugin import LevelPlugin, build_plugin
from .service import Service
from .stepper import REJECTABLE, Learned, LevelStepper, SharePlan, Stepped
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
    share_every: int = 0  # sharing on: ticks between exchanges with the peers
    share_peers: list = field(default_factory=list)  # the other robots whose same level shares
    share_timeout_s: float = 5.0  # the longest wait for the share of a live peer
    start_tick: int = 0  # a robot that joins later: its first tick


class LevelService(Service):
    def __init__(self, spec: LevelSpec, bus: BusConfig, plugin: LevelPlugin | None = None):
        super().__init__(f"{spec.robot}.{spec.level}", bus, robot=spec.robot, level=spec.level)
        self.spec = spec
        if plugin is None:
            plugin = build_plugin(spec.plugin, spec.params, spec.seed)
        if plugin.bottom != (spec.below is None):
            raise ValueError(f"level {spec.level!r}: plugin {spec.plugin!r} has bottom={plugin.bottom} "
                             f"but below={spec.below!r}")
        self.plugin = plugin
        self.core = LevelCore(plugin, spec.robot, spec.level, spec.out_dir, spec.checkpoint_every,
                              init_from=spec.init_from)
        sharing = SharePlan(spec.share_every, tuple(spec.share_peers)) if spec.share_every else None
        self.stepper = LevelStepper(self.core, above=spec.above, below=spec.below, reject_inputs=True,
                                    sharing=sharing, start_tick=spec.start_tick)
        self._peers_seen: set[str] = set()  # peers whose liveliness token we saw
        self._peers_gone: set[str] = set()  # ... and saw go away (not waited for)
        self._share_wait_since: float | None = None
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
        if s.share_every:
            self._open_sharing()
        self.declare_alive(keys.alive(s.robot, s.level))

    def _open_sharing(self) -> None:
        s = self.spec
        self.pub_share = self.publisher(keys.share(s.robot, s.level))
        for peer in s.share_peers:
            self.subscribe(keys.share(peer, s.level), Share, handler=self._on_share)
            self.watch_alive(keys.alive(peer, s.level), self._on_peer_alive)

    def _on_share(self, key: str, msg: Share) -> None:
        with self.lock:
            if self.stopping.is_set():
                return
            try:
                with self._lock:
                    self.stepper.put(msg)
            except REJECTABLE as e:
                self.reject(key, f"share of tick {msg.tick} from {msg.robot}: {e}")
            try:
                while self._try_step():
                    pass
            except Exception as e:
                self.fail(e)

    def _on_peer_alive(self, key: str, alive: bool) -> None:
        peer = keys.parse(key).robot
        with self.lock:
            if alive:
                self._peers_seen.add(peer)
                self._peers_gone.discard(peer)
            elif peer in self._peers_seen:
                log.warning("%s: peer %s is gone; exchanges go on without it", self.name, peer)
                self._peers_gone.add(peer)

    def _shares_to_skip(self, missing: list) -> frozenset | None:
        """The peers whose missing share not to wait for (dead, or overdue), or None to wait."""
        peers = {slot.partition(":")[2] for slot, _ in missing if slot.startswith("share:")}
        if not peers:
            self._share_wait_since = None
            return frozenset()
        if peers <= self._peers_gone:
            return frozenset(peers)
        now = time.monotonic()
        self._share_wait_since = self._share_wait_since or now
        if now - self._share_wait_since < self.spec.share_timeout_s:
            return None
        log.warning("%s: no share of tick %d from %s after %.1fs; merging without", self.name, missing[0][1],
                    ", ".join(sorted(peers)), self.spec.share_timeout_s)
        return frozenset(peers)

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
        without_shares = self._shares_to_skip(missing)
        if without_shares is None:
            return False
        missing = [m for m in missing if not m[0].startswith("share:")]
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
            ev = st.advance(without_report=without_report, without_shares=without_shares)
        if isinstance(ev, Stepped):
            self._waiting_since = self._share_wait_since = None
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
            if ev.share is not None:
                self.pub_share.put(encode(ev.share))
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

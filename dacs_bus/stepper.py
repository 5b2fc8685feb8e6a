"""One level's lockstep as a pure stepper: messages in, messages out.

A :class:`LevelStepper` owns, for one level, everything the lockstep of
``dacs_bus.plugin`` decides, so that every runner decides it the same way:

* which inputs tick ``t`` needs (:meth:`LevelStepper.needs`): ``sense(t)``;
  the above's ``cmd(t-1)``, which carries the command in force at t, unless
  the level is the top or t == 0; the below's ``report(t-1)`` unless it is
  the bottom or t == 0;
* the :class:`~dacs_bus.plugin.LevelInputs` of the tick, with the readings
  turned into a :class:`~dacs_bus.readings.Readings` (once per tick), and the
  calls of the plugin through its :class:`~dacs_bus.level_core.LevelCore`
  (trace file, checkpoints);
* the outgoing messages of the plugin's outputs (:func:`outgoing`): an
  ``Act`` (bottom) or a ``Cmd`` for the level below, and a ``Report``, the
  codec's dataclasses, not encoded;
* the :class:`~dacs_bus.plugin.Judgement` our learning gets from the above's
  ``cmd(t)`` (:func:`judgement_of`, the only place one is made);
* the skipped-tick rules: when the above skipped t-1 (it restarted, or we did
  and missed its message), the command in force at t is the one its next cmd
  carries; when it skipped t, we learn t without a judgement; a tick whose
  inputs are invalid (readings, or inputs the plugin refuses) is held when
  ``reject_inputs`` (the bus), and raises otherwise;
* sharing (:class:`SharePlan`, ``services.abm.sharing``): at the end of every
  tick t with ``(t + 1) % every == 0`` the level exports what it learned
  since the last exchange (a ``Share``, in :class:`Learned`), and it steps
  t+1 only once it has merged the ``Share`` of tick t of every peer (the
  same level of the other robots), in the peers' sorted order, so a run is
  the same in one process and over the bus. The runner names the peers to go
  on without (a dead one); a level that did not share at t (it resumed
  after t) merges nothing;
* a robot that joins later (``start_tick``): before that tick its level holds
  (the bottom's actuators hold, a level above repeats command 0), learns
  nothing and writes no trace row, but it takes part in the exchanges, so it
  starts from what the others learned.

It does no I/O and reads no clock. The bus runtime (``level_runtime``) files
what Zenoh delivers with :meth:`~LevelStepper.put`, calls
:meth:`~LevelStepper.advance` while it makes progress and publishes the
messages it returns; the only wait that needs a clock, for a report that is
overdue, is the runtime's: it then tells ``advance`` to go on without it. The
in-process runner (``deploy.run.inproc``) passes the very same message objects
between the steppers of a robot's levels in memory, and the test harness
(``dacs_bus.harness``) calls :meth:`~LevelStepper.step` and
:meth:`~LevelStepper.learn` directly.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

from .codec import Act, Cmd, Report, Sense, Share
from .level_core import LevelCore
from .lockstep import TickInbox
from .plugin import Judgement, LevelInputs, LevelOutputs
from .readings import Readings

log = logging.getLogger("dacs")

#: what a plugin may raise on inputs it cannot use (the tick is then rejected)
REJECTABLE = (ValueError, KeyError, TypeError, IndexError)
HOLD = (0, 0, 0, 0)  # the bottom's action for a rejected tick: every actuator holds


def judgement_of(cmd: Cmd) -> Judgement:
    """The judgement a level learns from: what the above's ``cmd(t)`` says of its transition into t."""
    return Judgement(r_g=cmd.r_g, performed=cmd.performed, verdicts=tuple(cmd.verdicts), goals=tuple(cmd.goals),
                     potentials=tuple(tuple(p) for p in cmd.potentials))


def outgoing(robot: str, tick: int, out: LevelOutputs, bottom: bool) -> tuple[Act | Cmd, Report]:
    """A plugin's outputs of ``tick`` as the messages that carry them: the action for the
    world (bottom) or the command and judgement for the level below, and our report."""
    if bottom:
        down = Act(tick=tick, robot=robot, action=[int(a) for a in out.action])
    else:
        down = Cmd(tick=tick, command=int(out.action), r_g=float(out.r_g_below), performed=bool(out.performed_below),
                   verdicts=[bool(v) for v in out.verdicts_below], goals=[float(g) for g in out.goals_below],
                   potentials=[[float(a), float(b)] for a, b in out.potentials_below])
    return down, Report(tick=tick, cost=float(out.report))


def readings_of(sense: Sense) -> Readings:
    """The typed readings of a ``sense`` message (:class:`~dacs_bus.readings.ReadingsError` if invalid)."""
    r = sense.readings
    return r if isinstance(r, Readings) else Readings.from_wire(r)


@dataclass(frozen=True)
class Stepped:
    """A tick stepped: the messages to send at once."""

    tick: int
    phase: int
    down: Act | Cmd  # the action for the world (bottom), else the command and judgement for the level below
    report: Report
    outputs: LevelOutputs
    rejected: str | None = None  # why the tick's inputs were rejected (the outputs then hold)

    @property
    def messages(self) -> tuple[Act | Cmd, Report]:
        return self.down, self.report


@dataclass(frozen=True)
class Learned:
    """A tick learned: its trace row (the telemetry), the judgement it learned from, and
    the ``Share`` to send the peers (sharing on, at an exchange tick)."""

    tick: int
    row: dict
    judgement: Judgement | None
    share: Share | None = None


@dataclass(frozen=True)
class SharePlan:
    """A level that shares: every ``every`` ticks, with ``peers`` (other robots' names)."""

    every: int
    peers: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ValueError(f"share every: expected an integer >= 1, got {self.every}")
        object.__setattr__(self, "peers", tuple(sorted(self.peers)))


class LevelStepper:
    """The lockstep of one level. ``above`` / ``below``: the names of the neighbouring
    levels (None at the top / bottom); the plugin's ``bottom`` must match ``below``."""

    def __init__(self, core: LevelCore, above: str | None = None, below: str | None = None,
                 reject_inputs: bool = False, sharing: SharePlan | None = None, start_tick: int = 0):
        plugin = core.plugin
        if plugin.bottom != (below is None):
            raise ValueError(f"level {core.level!r}: plugin {type(plugin).__name__} has bottom={plugin.bottom} "
                             f"but below={below!r}")
        self.core, self.plugin = core, plugin
        self.robot, self.level, self.name = core.robot, core.level, f"{core.robot}.{core.level}"
        self.above, self.below = above, below
        self.reject_inputs = reject_inputs
        self.inbox = TickInbox()
        if core.last_tick is not None:  # resumed: the ticks up to the checkpoint are done
            self.inbox.done_tick = core.last_tick
        self.sent: list[Stepped] = []  # the last two ticks stepped (a neighbour that missed them asks again)
        self._stepped: Stepped | None = None  # stepped, awaiting its judgement
        self._command: tuple[int, int] | None = None  # (tick of the cmd that carried it, command)
        self.start_tick = int(start_tick)
        self.sharing = sharing
        self._own_share: Share | None = None  # exported, awaiting the peers' of its tick
        self._peer_shares: dict[int, dict[str, Share | None]] = {}  # tick -> peer -> share (None: rejected)
        if sharing is not None:
            if not all(callable(getattr(plugin, m, None)) for m in ("share_enable", "share_export",
                                                                       "share_check", "share_merge")):
                raise ValueError(f"level {core.level!r}: plugin {type(plugin).__name__} cannot share what it "
                                 f"learns (it is not an adaptive level)")
            if self.robot in sharing.peers:
                raise ValueError(f"level {self.name}: a robot is not its own peer")
            plugin.share_enable()

    @property
    def top(self) -> bool:
        return self.above is None

    @property
    def bottom(self) -> bool:
        return self.below is None

    @property
    def pending(self) -> Stepped | None:
        """The tick stepped and not yet learned."""
        return self._stepped

    # --- the rules

    def needs(self, t: int) -> list[tuple[str, int]]:
        """The inputs (slot, tick) that stepping tick ``t`` needs."""
        need = [("sense", t)]
        if t > 0 and not self.top:
            need.append(("cmd", t - 1))
        if t > 0 and not self.bottom:
            need.append(("report", t - 1))
        return need

    def _command_at(self, t: int) -> tuple[int, int | None] | None:
        """(the command in force at ``t``, the tick of the later cmd it came from when the
        above skipped t-1, else None), or None while it is not known."""
        if self._command is not None and self._command[0] == t - 1:
            return self._command[1], None
        box = self.inbox
        cmd = box.get("cmd", t - 1)
        if cmd is not None:
            return cmd.command, None
        later = [k for k in box.ticks("cmd") if k >= t]
        if not later:
            return None
        return box.get("cmd", later[0]).command, later[0]

    def _judgement_known(self, t: int) -> bool:
        """Whether the above's word on tick ``t`` is in: its cmd(t), or a later one (it skipped t)."""
        return self.top or any(k >= t for k in self.inbox.ticks("cmd"))

    def next_tick(self) -> int | None:
        """The next tick to step: the first one after the last done whose sense is in."""
        done = self.inbox.done_tick
        return next((t for t in self.inbox.ticks("sense") if t > done), None)

    def shares_missing(self, without: frozenset | set = frozenset()) -> list[str]:
        """The peers whose share of our last exchange tick is not in (none pending: []),
        leaving out ``without``."""
        if self._own_share is None:
            return []
        got = self._peer_shares.get(self._own_share.tick, {})
        return [p for p in self.sharing.peers if p not in got and p not in without]

    def missing(self) -> list[tuple[str, int]] | None:
        """What the next :meth:`advance` waits for: [] when it can go on, None when there is
        nothing to do (no new sense). A peer's share is ``("share:<peer>", tick)``."""
        if self._stepped is not None:
            t = self._stepped.tick
            return [] if self._judgement_known(t) else [("cmd", t)]
        miss = [(f"share:{p}", self._own_share.tick) for p in self.shares_missing()]
        t = self.next_tick()
        if t is None:
            return miss or None
        if t > 0 and not self.top and self._command_at(t) is None:
            miss.append(("cmd", t - 1))
        if t > 0 and not self.bottom and not self.inbox.has("report", t - 1):
            miss.append(("report", t - 1))
        return miss

    # --- driven by messages (the bus runtime, the in-process runner)

    def put(self, msg: Sense | Cmd | Report | Share) -> bool:
        """File an incoming message; False for one of a tick already done (or of no use here).
        A peer's ``Share`` the plugin finds malformed raises ValueError (the runner rejects
        it) and counts as received: the merge goes on without it."""
        if isinstance(msg, Share):
            return self._put_share(msg)
        if isinstance(msg, Sense):
            return self.inbox.put("sense", msg.tick, msg)
        if isinstance(msg, Cmd):
            return not self.top and self.inbox.put("cmd", msg.tick, msg)
        if isinstance(msg, Report):
            return not self.bottom and self.inbox.put("report", msg.tick, msg)
        raise TypeError(f"{self.name}: no input slot for a {type(msg).__name__}")

    def _put_share(self, msg: Share) -> bool:
        if self.sharing is None or msg.robot not in self.sharing.peers:
            return False
        if self._own_share is None and msg.tick <= self.inbox.done_tick - self.sharing.every:
            return False  # an exchange already gone by
        box = self._peer_shares.setdefault(msg.tick, {})
        try:
            self.plugin.share_check(msg.segments)
        except REJECTABLE:
            box[msg.robot] = None
            raise
        box[msg.robot] = msg
        return True

    def _merge(self) -> None:
        own = self._own_share
        got = self._peer_shares.get(own.tick, {})
        absent = [p for p in self.sharing.peers if got.get(p) is None]
        if absent:
            log.warning("%s: exchange of tick %d without %s", self.name, own.tick, ", ".join(absent))
        group = sorted([self.robot] + [p for p in self.sharing.peers if got.get(p) is not None])
        self.plugin.share_merge([own.segments if r == self.robot else got[r].segments for r in group],
                                group.index(self.robot))
        self._own_share = None
        for k in [k for k in self._peer_shares if k <= own.tick]:
            del self._peer_shares[k]

    def advance(self, without_report: bool = False, without_shares: frozenset | set = frozenset()
                ) -> Stepped | Learned | None:
        """Learn the tick stepped, or step the next one, if its inputs are in; None when
        waiting. ``without_report``: step even though the below's report is missing;
        ``without_shares``: peers whose share of the last exchange not to wait for."""
        if self._stepped is not None:
            return self._learn_from_inbox()
        if self._own_share is not None:
            if self.shares_missing(without_shares):
                return None
            self._merge()
        t = self.next_tick()
        if t is None:
            return None
        box, command, later = self.inbox, None, None
        if t > 0 and not self.top:
            found = self._command_at(t)
            if found is None:
                return None
            command, later = found
        report = None
        if t > 0 and not self.bottom:
            report = box.get("report", t - 1)
            if report is None and not without_report:
                return None
        if command is not None:
            if later is not None:
                log.info("%s: no cmd(%d) from %s; going on with the command of its cmd(%d)", self.name, t - 1,
                         self.above, later)
            self._command = (t - 1, command)
        return self.step(box.get("sense", t), command, report)

    def _learn_from_inbox(self) -> Learned | None:
        t = self._stepped.tick
        judgement = None
        if not self.top:
            cmd = self.inbox.get("cmd", t)
            if cmd is not None:
                judgement = judgement_of(cmd)
                self._command = (t, cmd.command)
            elif any(k > t for k in self.inbox.ticks("cmd")):
                log.warning("%s: no judgement of tick %d from %s (it skipped the tick); learning without",
                            self.name, t, self.above)
            else:
                return None
        return self.learn(judgement)

    # --- one tick (every runner ends here)

    def step(self, sense: Sense, command: int | None = None, report: Report | None = None) -> Stepped:
        """Step tick ``sense.tick`` on these inputs; the messages to send."""
        if self._stepped is not None:
            raise RuntimeError(f"{self.name}: tick {sense.tick} stepped before tick {self._stepped.tick} was learned")
        t, phase = sense.tick, sense.phase
        if t < self.start_tick:  # not joined yet: hold, learn nothing
            self.core.skip(t, phase)
            return self._record(t, phase, LevelOutputs(action=list(HOLD) if self.bottom else 0), None)
        what = "invalid readings"
        try:
            readings = readings_of(sense)
            what = "plugin rejected the inputs"
            inputs = LevelInputs(tick=t, phase=phase, sense=readings, command=command,
                                 report_below=None if report is None else report.cost)
            out = self.core.tick(inputs)
        except REJECTABLE as e:
            if not self.reject_inputs:
                raise
            # inputs the level cannot use: keep the lockstep going with a safe output (hold at
            # the bottom, the last command above), and no learning
            last = self.sent[-1].outputs.action if self.sent and not self.bottom else 0
            self.core.skip(t, phase)
            return self._record(t, phase, LevelOutputs(action=list(HOLD) if self.bottom else last),
                                f"{what} of tick {t}: {type(e).__name__}: {e}")
        return self._record(t, phase, out, None)

    def _record(self, t: int, phase: int, out: LevelOutputs, rejected: str | None) -> Stepped:
        down, report = outgoing(self.robot, t, out, self.bottom)
        st = Stepped(t, phase, down, report, out, rejected)
        self.sent = [x for x in self.sent if x.tick == t - 1] + [st]
        self._stepped = st
        return st

    def learn(self, judgement: Judgement | None) -> Learned:
        """Learn the tick stepped from the above's judgement (None: none came)."""
        st = self._stepped
        if st is None:
            raise RuntimeError(f"{self.name}: no tick stepped to learn")
        row = self.core.finish(judgement) if self.core.pending else {}
        self._stepped = None
        self.inbox.finish(st.tick)
        share = None
        if self.sharing is not None and (st.tick + 1) % self.sharing.every == 0:
            share = self._own_share = Share(tick=st.tick, robot=self.robot, segments=self.plugin.share_export())
        return Learned(st.tick, row, judgement, share)

    def close(self) -> None:
        """Learn a tick still awaiting its judgement without it, then close the level's files."""
        if self._stepped is not None:
            self.learn(None)
        self.core.close()

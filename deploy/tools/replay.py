"""Replay of a recording (``dacs replay``): one level checked against it, or the
whole recording put back on the bus.

**Level replay** (replay equivalence): the level's plugin is built from the
spec recorded with the run (plugin, params, seed, neighbours; an ``--init``
checkpoint from the file's attachment) and runs in the real lockstep stepper
(``dacs_bus.stepper.LevelStepper``), fed tick by tick with the recorded inputs
as the bus runtime receives them: ``sense(t)`` (whose readings carry the
actuator faults), the above's ``cmd(t-1)`` (the command in force at t) and the
below's ``report(t-1)``; then the above's ``cmd(t)``, its judgement, which the
level learns from. Its outputs of every tick, the ``act(t)`` or the below's
``cmd(t)`` and its ``report(t)``, are compared with the recorded ones, field by
field and exactly (msgpack carries float64 unchanged). A deterministic run
replays identically; the first difference is where a level's behaviour changed.

**Bus replay** republishes every recorded message on its key with its
encoding, at the recorded pace or as fast as the bus takes them.
"""
from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass, fields
from pathlib import Path

from dacs_bus import keys
from dacs_bus.codec import Act, Cmd, CodecError, Message, Report, Sense, decode

from deploy.tools.recording import META_DEPLOYMENT, RecordedMessage, RecordingError, Scan, read_messages


class ReplayError(RecordingError):
    """A recording that cannot be replayed as asked (names the file and what is missing)."""


@dataclass
class Difference:
    tick: int
    key: str
    recorded: Message | None
    replayed: Message

    def describe(self) -> str:
        if self.recorded is None:
            return f"tick {self.tick}: {self.key}: not in the recording; replayed {self.replayed}"
        diffs = [f"{f.name}: recorded {getattr(self.recorded, f.name)!r}, replayed {getattr(self.replayed, f.name)!r}"
                 for f in fields(self.replayed) if getattr(self.recorded, f.name) != getattr(self.replayed, f.name)]
        return f"tick {self.tick}: {self.key}: " + "; ".join(diffs)


@dataclass
class LevelReplay:
    level: str  # ROBOT/LEVEL
    ticks: int  # ticks compared
    first_tick: int | None
    difference: Difference | None
    complete: bool  # the recording was finished (footer), not cut off
    note: str = ""

    @property
    def identical(self) -> bool:
        return self.difference is None and self.ticks > 0


def recorded_levels(path: str | Path, scan: Scan) -> list[dict]:
    meta = scan.metadata.get(META_DEPLOYMENT)
    if meta is None:
        raise ReplayError(f"{path}: no deployment recorded (metadata {META_DEPLOYMENT!r}); level replay needs a "
                          f"recording made with `dacs up FILE --record`")
    return json.loads(meta["levels"])


def level_spec(path, scan: Scan, robot: str, level: str) -> dict:
    levels = recorded_levels(path, scan)
    for s in levels:
        if s["robot"] == robot and s["level"] == level:
            return dict(s)
    names = sorted(f"{s['robot']}/{s['level']}" for s in levels)
    raise ReplayError(f"{path}: no level {robot}/{level} in the recorded deployment; expected one of {names}")


def apply_sets(spec: dict, sets: list[str]) -> dict:
    """``--set LEVEL.KEY=VALUE`` on the replayed level's params (other levels' sets are ignored)."""
    from deploy.run.deployment import DeploymentError, parse_set

    params = json.loads(json.dumps(spec.get("params") or {}))
    for text in sets:
        name, path, value = parse_set(text)
        if name != spec["level"]:
            raise DeploymentError(f"--set {text!r}: the level replayed is {spec['level']!r}")
        d = params
        for k in path[:-1]:
            d = d.setdefault(k, {})
            if not isinstance(d, dict):
                raise DeploymentError(f"--set {text!r}: {k!r} is not a table")
        d[path[-1]] = value
    return {**spec, "params": params}


class _Slots:
    """First message per tick of one key (resends repeat what was sent: the first counts)."""

    def __init__(self, kind: type[Message]):
        self.kind, self.by_tick, self.rejects = kind, {}, 0

    def add(self, m: RecordedMessage) -> None:
        try:
            msg = decode(m.data, self.kind)
        except CodecError:
            self.rejects += 1
            return
        self.by_tick.setdefault(msg.tick, msg)


def _build_stepper(spec: dict, scan: Scan, tmp: str):
    from dacs_bus.level_core import LevelCore
    from dacs_bus.plugin import build_plugin
    from dacs_bus.stepper import LevelStepper

    for k, what in (("share_every", "shares what it learns with other robots"),
                    ("start_tick", "joins the run late")):
        if spec.get(k):
            raise ReplayError(f"level {spec['robot']}/{spec['level']} {what} ({k}); level replay does not "
                              f"cover that yet")
    init = None
    if spec.get("init_attachment"):
        data = scan.attachments.get(spec["init_attachment"])
        if data is None:
            raise ReplayError(f"attachment {spec['init_attachment']!r} (the level's --init checkpoint) is missing")
        init = Path(tmp) / "init.ckpt"
        init.write_bytes(data)
    try:
        plugin = build_plugin(spec["plugin"], spec.get("params") or {}, spec["seed"])
    except (ValueError, TypeError, KeyError) as e:
        raise ReplayError(f"level {spec['robot']}/{spec['level']}: plugin {spec['plugin']!r} refuses the "
                          f"params: {e}") from None
    core = LevelCore(plugin, spec["robot"], spec["level"], None, spec.get("checkpoint_every", 1000),
                     init_from=init)
    return LevelStepper(core, above=spec.get("above"), below=spec.get("below"))


def replay_level(path: str | Path, robot: str, level: str, sets: list[str] = ()) -> LevelReplay:
    """Feed ROBOT/LEVEL's plugin the recorded inputs through the lockstep stepper and
    compare its outputs with the recorded ones, tick by tick, up to the first difference."""
    from dacs_bus.stepper import Stepped

    scan = Scan()
    prefix = f"{keys.ROOT}/{robot}/"
    mine = [m for m in read_messages(path, scan) if m.key.startswith(prefix)]  # one pass: the metadata too
    spec = apply_sets(level_spec(path, scan, robot, level), list(sets))
    above, below = spec.get("above"), spec.get("below")
    k_sense, k_report = keys.sense(robot), keys.report(robot, level)
    k_down = keys.act(robot) if below is None else keys.cmd(robot, below)
    k_cmd = keys.cmd(robot, level) if above is not None else None
    k_below = keys.report(robot, below) if below is not None else None
    want = {k_sense: _Slots(Sense), k_down: _Slots(Act if below is None else Cmd), k_report: _Slots(Report)}
    if k_cmd:
        want[k_cmd] = _Slots(Cmd)
    if k_below:
        want[k_below] = _Slots(Report)
    for m in mine:
        s = want.get(m.key)
        if s is not None:
            s.add(m)
    name = f"{robot}/{level}"
    senses = want[k_sense].by_tick
    if not senses:
        raise ReplayError(f"{path}: no {k_sense} recorded")
    t0 = min(senses)
    if t0 != 0:
        raise ReplayError(f"{path}: the recording starts at tick {t0}; replay steps the level from tick 0")
    cmds = want[k_cmd].by_tick if k_cmd else {}
    reports = want[k_below].by_tick if k_below else {}
    downs, ups = want[k_down].by_tick, want[k_report].by_tick
    last = max(senses)
    n, note = 0, ""
    with tempfile.TemporaryDirectory(prefix="dacs-replay-") as tmp:
        st = _build_stepper(spec, scan, tmp)
        try:
            for t in range(last + 1):
                if t not in senses:
                    note = f"no {k_sense} of tick {t} in the recording"
                    break
                if t not in downs or t not in ups:
                    note = f"the recording ends before the level's outputs of tick {t}"
                    break
                st.put(senses[t])
                if t > 0 and t - 1 in cmds:
                    st.put(cmds[t - 1])
                elif t > 0 and cmds:  # the above skipped t-1 (it restarted): its next cmd says what holds
                    later = next((k for k in sorted(cmds) if k >= t), None)
                    if later is not None:
                        st.put(cmds[later])
                if t > 0 and t - 1 in reports:
                    st.put(reports[t - 1])
                ev = st.advance()
                if ev is None:
                    missing = st.missing() or []
                    if missing and all(slot == "report" for slot, _ in missing):
                        ev = st.advance(without_report=True)  # as the level did, when its below restarted
                    if ev is None:
                        note = f"tick {t}: the recording lacks {missing}"
                        break
                assert isinstance(ev, Stepped)
                for key, rec, out in ((k_down, downs.get(t), ev.down), (k_report, ups.get(t), ev.report)):
                    if rec != out:
                        return LevelReplay(name, n, t0, Difference(t, key, rec, out), scan.complete)
                n += 1
                if t in cmds:
                    st.put(cmds[t])
                if st.pending is not None:
                    if st.advance() is None:  # the above's judgement of t is not in: learn without it
                        st.learn(None)
        finally:
            st.close()
    if not scan.complete:
        note = (note + "; " if note else "") + f"the file was cut short ({scan.error}): replayed what it holds"
    return LevelReplay(name, n, t0, None, scan.complete, note)


def republish(path: str | Path, session, speed: str = "recorded", keyexpr: str | None = None) -> int:
    """Put every recorded message back on the bus (its key, its encoding), in the order
    received, at the recorded pace (``recorded``) or as fast as the bus takes them (``max``);
    the number published."""
    import zenoh

    pubs: dict[tuple[str, str], object] = {}
    t_first = w_first = None
    n = 0
    sel = None if keyexpr is None else zenoh.KeyExpr(keyexpr)
    try:
        for m in read_messages(path):
            if sel is not None and not sel.intersects(zenoh.KeyExpr(m.key)):
                continue
            if speed == "recorded":
                if t_first is None:
                    t_first, w_first = m.log_time, time.monotonic()
                delay = (m.log_time - t_first) / 1e9 - (time.monotonic() - w_first)
                if delay > 0:
                    time.sleep(delay)
            pub = pubs.get((m.key, m.encoding))
            if pub is None:
                pub = pubs[(m.key, m.encoding)] = session.declare_publisher(
                    m.key, encoding=zenoh.Encoding(m.encoding), congestion_control=zenoh.CongestionControl.BLOCK,
                    reliability=zenoh.Reliability.RELIABLE)
            pub.put(m.data)
            n += 1
    finally:
        for p in pubs.values():
            p.undeclare()
    return n

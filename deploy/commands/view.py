"""``dacs view``: the running deployment in the Rerun viewer (``deploy/tools/viewer.py``
says what is logged). Needs the ``viewer`` extra: ``pip install 'dacs[viewer]'``.

``--spawn`` opens the viewer (needs a display), ``--save PATH.rrd`` writes a
recording headless; both may be given. It runs until Ctrl-C, or until the run
is over: the world said it is done, or has been gone for ``WORLD_GONE_S``.

The bus's callbacks only queue the raw payloads (``sense`` is control
traffic, published reliably with congestion control BLOCK, so a subscriber
that stalled Zenoh's threads would slow the lockstep); the main thread
decodes and logs them. If it falls behind, the oldest are dropped, counted,
and said at the end.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path

SENSE = "dacs/*/world/sense"
TELEMETRY = "dacs/*/*/telemetry"
WORLDS = "dacs/_world/*/alive"
DONE = "dacs/_world/*/done"
WORLD_GONE_S = 15.0  # a world gone this long is not coming back (a restart takes a few seconds)
QUEUE = 20_000  # payloads held at most (about 2 minutes of one robot's sense at 160 ticks/s)


class Feed:
    """Payloads from the bus, in arrival order, with a count of those dropped, and
    whether the run is over: a world said it is done, or a world seen has been
    gone for ``gone_s`` (stopped or dead, and not restarted)."""

    def __init__(self, maxlen: int = QUEUE, gone_s: float = WORLD_GONE_S, clock=time.monotonic):
        self.q: deque = deque(maxlen=maxlen)
        self.dropped = 0
        self.done = False
        self.gone_s, self.clock = gone_s, clock
        self._lock = threading.Lock()
        self.worlds_alive: set[str] = set()
        self.gone_since: float | None = None  # when the last world seen left
        self.changed = threading.Event()

    def put(self, key: str, data: bytes) -> None:
        with self._lock:  # Zenoh may call from several threads
            if len(self.q) == self.q.maxlen:
                self.dropped += 1
            self.q.append((key, data))
        self.changed.set()

    def world(self, key: str, alive: bool) -> None:
        with self._lock:
            (self.worlds_alive.add if alive else self.worlds_alive.discard)(key)
            self.gone_since = None if self.worlds_alive else self.clock()
        self.changed.set()

    def world_done(self) -> None:
        self.done = True
        self.changed.set()

    @property
    def over(self) -> bool:
        since = self.gone_since
        return self.done or (since is not None and self.clock() - since >= self.gone_s)


def cmd_view(args) -> int:
    if not args.spawn and not args.save:
        raise SystemExit("dacs: view: expected --spawn (open the viewer), --save PATH.rrd (write a recording), "
                         "or both")
    if args.save and not str(args.save).endswith(".rrd"):
        raise SystemExit(f"dacs: view: --save {args.save}: expected a path ending in .rrd")
    if args.save and not Path(args.save).resolve().parent.is_dir():
        raise SystemExit(f"dacs: view: --save {args.save}: expected a path in an existing folder")
    if args.spawn and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or
                                                              os.environ.get("WAYLAND_DISPLAY")):
        # the viewer would fail to open and the SDK would stream into nothing
        raise SystemExit("dacs: view: --spawn needs a display ($DISPLAY or $WAYLAND_DISPLAY); headless, "
                         "use --save PATH.rrd and open it elsewhere with `rerun PATH.rrd`")
    try:
        import rerun as rr
    except ImportError:
        raise SystemExit("dacs: view: needs the Rerun SDK: pip install 'dacs[viewer]' (or rerun-sdk)") from None
    import zenoh

    from dacs_bus import keys
    from dacs_bus.codec import CodecError, Sense, Telemetry, decode
    from deploy.security import open_client

    from deploy.security import CredentialError
    from deploy.tools.viewer import FLUSH_S, RerunLog
    from deploy.commands.top import command_names

    try:
        session = open_client(args.connect, credentials=args.credentials)
    except (ConnectionError, zenoh.ZError) as e:
        raise SystemExit(f"dacs: view: no Zenoh router reachable at {args.connect or 'the default endpoint'}: "
                         f"{e}") from None
    except CredentialError as e:
        raise SystemExit(f"dacs: view: {e}") from None
    rec = rr.RecordingStream("dacs", recording_id=None)
    try:
        what = "--spawn"
        if args.spawn:
            # the viewer beside this Python (a venv's bin/ need not be on PATH), else PATH's
            here = Path(sys.executable).parent / "rerun"
            rr.spawn(connect=not args.save, recording=rec, executable_path=str(here) if here.exists() else None)
        what = f"--save {args.save}"
        if args.spawn and args.save:
            rec.set_sinks(rr.GrpcSink(), rr.FileSink(args.save))
        elif args.save:
            rec.save(args.save)
    except (RuntimeError, OSError) as e:  # e.g. no viewer to spawn, a file that cannot be written
        session.close()
        raise SystemExit(f"dacs: view: {what}: {e}") from None
    log = RerunLog(rr, rec)
    feed = Feed()
    stop = threading.Event()
    old = {sig: signal.signal(sig, lambda *_: (stop.set(), feed.changed.set()))
           for sig in (signal.SIGINT, signal.SIGTERM)}
    plugins = _plugins(session)
    names: dict[tuple[str, str], tuple | None] = {}
    logged = rejected = 0
    with session as s:
        decls = [s.declare_subscriber(SENSE, lambda smp: feed.put(str(smp.key_expr), smp.payload.to_bytes())),
                 s.declare_subscriber(TELEMETRY, lambda smp: feed.put(str(smp.key_expr), smp.payload.to_bytes())),
                 s.liveliness().declare_subscriber(
                     WORLDS, lambda smp: feed.world(str(smp.key_expr), smp.kind == zenoh.SampleKind.PUT),
                     history=True),
                 s.declare_subscriber(DONE, lambda _smp: feed.world_done())]
        print(f"dacs: view: logging {SENSE} and {TELEMETRY} to "
              f"{' and '.join(x for x in ('the viewer' if args.spawn else '', args.save or '') if x)}; "
              f"Ctrl-C to stop", flush=True)

        def handle(key: str, data: bytes) -> None:
            nonlocal logged, rejected
            try:
                p = keys.parse(key)
                if p.topic == "sense":
                    m = decode(data, Sense)
                    log.sense(p.robot, m.tick, m.readings)
                else:
                    m = decode(data, Telemetry)
                    k = (p.robot, p.level)
                    if k not in names:
                        plugin = plugins.get(k) or _plugins(s).get(k)
                        names[k] = command_names(plugin) if plugin else None
                    log.telemetry(p.robot, p.level, m.tick, m.data, names[k])
                logged += 1
            except (CodecError, keys.KeyError_) as e:
                rejected += 1
                if rejected <= 3:
                    print(f"dacs: view: rejected a message on {key}: {e}", file=sys.stderr)

        try:
            while not stop.is_set():
                if log.pending_s() >= FLUSH_S:
                    log.flush()
                if not feed.q:
                    if feed.over:
                        break
                    feed.changed.wait(FLUSH_S / 2)
                    feed.changed.clear()
                    continue
                handle(*feed.q.popleft())
        finally:
            for d in decls:
                d.undeclare()
            for sig, h in old.items():
                signal.signal(sig, h)
        while feed.q:  # what came before the stop
            handle(*feed.q.popleft())
    log.flush()
    rec.flush()
    rec.disconnect()
    print(f"dacs: view: {logged} messages logged, {rejected} rejected, {feed.dropped} dropped (the view "
          f"fell behind){'; wrote ' + str(args.save) if args.save else ''}", flush=True)
    return 0


def _plugins(session) -> dict[tuple[str, str], str]:
    """Each level's plugin, from the supervisor's status (empty without a supervisor)."""
    import msgpack

    from dacs_bus import keys

    from deploy.run.supervisor import SUPERVISOR

    for rep in session.get(keys.health(SUPERVISOR), timeout=2.0):
        if rep.ok:
            try:
                st = msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
                return {(x["robot"], x["level"]): x["plugin"] for x in st["services"] if x.get("plugin")}
            except Exception:
                return {}
    return {}


def register(sub) -> None:
    view = sub.add_parser("view", help="show the running deployment in the Rerun viewer, or save it as .rrd")
    view.add_argument("--connect", help="Zenoh endpoint (default tcp/127.0.0.1:7447 or $DACS_CONNECT)")
    view.add_argument("--credentials", metavar="FILE",
                      help="credential file (default $DACS_CREDENTIALS, else the tool credential of your "
                           "'dacs up' on that port)")
    view.add_argument("--spawn", action="store_true", help="open the Rerun viewer (needs a display)")
    view.add_argument("--save", metavar="PATH.rrd", help="write the recording to this file (headless)")
    view.set_defaults(fn=cmd_view)

"""``dacs record`` (the bus to an MCAP file) and ``dacs replay`` (a level against a
recording, or the recording back on the bus); see ``deploy.tools.recording`` and ``deploy.tools.replay``."""
from __future__ import annotations

import signal
import sys
import threading


def cmd_record(args) -> int:
    import zenoh

    from deploy.tools.recording import RecorderSpec, background_priority, start_recording
    from deploy.commands.tools import _session

    try:
        zenoh.KeyExpr(args.keyexpr)
    except zenoh.ZError as e:
        raise SystemExit(f"dacs: key expression {args.keyexpr!r} is not valid: {str(e).split(' at ')[0]}") from None
    background_priority()  # the lockstep first: this process's threads all inherit it
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    with _session(args.connect) as session:
        try:
            rec, sub = start_recording(session, RecorderSpec(path=args.path, name="dacs-record",
                                                             keyexpr=args.keyexpr))
        except OSError as e:
            raise SystemExit(f"dacs: cannot write {args.path}: {e}") from None
        print(f"dacs: recording {args.keyexpr} to {args.path} (Ctrl-C stops)", flush=True)
        try:
            stop.wait()
        finally:
            sub.undeclare()
            n = rec.close()
    print(f"dacs: {n} messages in {args.path}", flush=True)
    return 0


def cmd_replay(args) -> int:
    from deploy.run.deployment import DeploymentError
    from deploy.tools.recording import RecordingError
    from deploy.tools.replay import replay_level, republish

    try:
        if args.level:
            robot, sep, level = args.level.partition("/")
            if not sep or not robot or not level:
                raise RecordingError(f"--level {args.level!r}: expected ROBOT/LEVEL, e.g. r0/locomotion")
            r = replay_level(args.path, robot, level, args.sets)
            if r.note:
                print(f"dacs: {r.note}", file=sys.stderr)
            if r.difference is not None:
                print(f"{r.level}: differs at {r.difference.describe()} ({r.ticks} ticks identical before)")
                return 1
            if not r.ticks:
                print(f"{r.level}: no tick to compare", file=sys.stderr)
                return 1
            print(f"{r.level}: identical ({r.ticks} ticks)")
            return 0
        from deploy.commands.tools import _session

        with _session(args.connect) as session:
            n = republish(args.path, session, speed=args.speed)
        print(f"dacs: {n} messages republished from {args.path}", flush=True)
        return 0
    except (RecordingError, DeploymentError, OSError) as e:
        print(f"dacs: {e}", file=sys.stderr)
        return 2


def register(sub) -> None:
    rec = sub.add_parser("record", help="record bus messages to an MCAP file until Ctrl-C")
    rec.add_argument("keyexpr", help="what to record, e.g. 'dacs/**'")
    rec.add_argument("path", help="the MCAP file to write")
    rec.add_argument("--connect", help="Zenoh endpoint (default tcp/127.0.0.1:7447 or $DACS_CONNECT)")
    rec.set_defaults(fn=cmd_record)
    rep = sub.add_parser("replay", help="check a level against a recording, or republish it on the bus")
    rep.add_argument("path", help="an MCAP file from dacs up --record or dacs record")
    how = rep.add_mutually_exclusive_group(required=True)
    how.add_argument("--level", metavar="ROBOT/LEVEL",
                     help="feed the level's plugin the recorded inputs and compare its outputs, tick by tick")
    how.add_argument("--bus", action="store_true", help="republish every recorded message on the bus")
    rep.add_argument("--speed", choices=("recorded", "max"), default="recorded", help="with --bus: the pace")
    rep.add_argument("--set", dest="sets", action="append", default=[], metavar="LEVEL.KEY=VALUE",
                     help="with --level: override one of the level's recorded parameters (VALUE is TOML)")
    rep.add_argument("--connect", help="with --bus: Zenoh endpoint (default tcp/127.0.0.1:7447 or $DACS_CONNECT)")
    rep.set_defaults(fn=cmd_replay)

"""Tools on a running bus: ``dacs ps``, ``dacs echo``, ``dacs policy``."""
from __future__ import annotations

import json
import sys


def _session(connect: str | None):
    from deploy.security import CredentialError, open_client

    try:
        return open_client(connect)
    except (ConnectionError, CredentialError) as e:
        raise SystemExit(f"dacs: {e}") from None


def list_services(connect: str | None = None, timeout: float = 2.0) -> list[dict]:
    """Live services: liveliness tokens, joined with each service's health reply."""
    import msgpack

    from dacs_bus import keys

    with _session(connect) as s:
        alive = sorted(str(r.ok.key_expr) for r in s.liveliness().get(keys.ALL_ALIVE, timeout=timeout) if r.ok)
        health = {}
        for rep in s.get(keys.ALL_HEALTH, timeout=timeout):
            if rep.ok:
                try:
                    h = msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
                    health[h["name"]] = h
                except Exception:
                    continue
    out = []
    for k in alive:
        try:
            p = keys.parse(k)
        except keys.KeyError_:
            continue  # a token outside the dacs scheme
        if p.robot == "_world":
            name, robot, level = p.level, "", "world"
        elif p.robot == "_svc":  # a recorder
            name, robot, level = p.level, "", p.level
        elif p.robot == "_collective":  # dacs_bus.collective_runtime.service_name
            name, robot, level = f"collective.{p.level}", "", p.level
        else:
            name, robot, level = f"{p.robot}.{p.level}", p.robot, p.level
        h = health.get(name, {})
        out.append({"name": name, "robot": robot, "level": level, "pid": h.get("pid"),
                    "state": h.get("state", "alive"), "ticks": h.get("ticks"),
                    "rejects": h.get("rejects_total"), "key": k})
    return out


def cmd_ps(args) -> int:
    rows = list_services(args.connect)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{'NAME':24} {'ROBOT':8} {'PID':>7} {'STATE':9} {'TICKS':>8} {'REJECTS':>7}")
    for r in rows:
        print(f"{r['name']:24} {r['robot']:8} {str(r['pid']):>7} {r['state']:9} {str(r['ticks']):>8} "
              f"{str(r['rejects']):>7}")
    return 0


def cmd_echo(args) -> int:
    import queue

    from dacs_bus.codec import CodecError, decode

    q: queue.SimpleQueue = queue.SimpleQueue()
    with _session(args.connect) as s:
        sub = s.declare_subscriber(args.keyexpr, lambda smp: q.put((str(smp.key_expr), smp.payload.to_bytes())))
        n = 0
        try:
            while args.count is None or n < args.count:
                try:
                    key, data = q.get(timeout=0.2)
                except queue.Empty:
                    continue
                try:
                    m = decode(data)
                    body = {"type": m.TYPE, **{k: getattr(m, k) for k in m.__dataclass_fields__}}
                except CodecError as e:
                    body = {"undecodable": str(e), "bytes": len(data)}
                print(json.dumps({"key": key, **body}, default=str) if args.json else f"{key} {body}", flush=True)
                n += 1
        except KeyboardInterrupt:
            pass
        sub.undeclare()
    return 0


def cmd_policy(args) -> int:
    import msgpack

    from dacs_bus import keys

    with _session(args.connect) as s:
        sel = keys.policy(args.robot, args.level)
        params = []
        if args.command is not None:
            params.append(f"command={args.command}")
        if args.state:
            params.append(f"state={args.state}")
        replies = list(s.get(sel + ("?" + ";".join(params) if params else ""), timeout=5.0))
    for rep in replies:
        if rep.ok:
            print(json.dumps(msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False), default=str))
            return 0
        print(f"error: {msgpack.unpackb(rep.err.payload.to_bytes(), raw=False)}", file=sys.stderr)
        return 1
    print(f"no level answers {keys.policy(args.robot, args.level)}", file=sys.stderr)
    return 1


def _credentials_file(path: str) -> str:
    """``--credentials FILE``: every tool's session takes it as $DACS_CREDENTIALS."""
    import os

    from deploy.security import ENV_CREDENTIALS

    os.environ[ENV_CREDENTIALS] = path
    return path


def connect_opts(sp) -> None:
    sp.add_argument("--connect", help="Zenoh endpoint (default tcp/127.0.0.1:7447 or $DACS_CONNECT)")
    sp.add_argument("--credentials", metavar="FILE", type=_credentials_file,
                    help="credential file (default $DACS_CREDENTIALS, else the tool credential of "
                         "your 'dacs up' on that port: <run folder>/security/tool.json)")
    sp.add_argument("--json", action="store_true")


def register(sub) -> None:
    ps = sub.add_parser("ps", help="list live services")
    connect_opts(ps)
    ps.set_defaults(fn=cmd_ps)
    echo = sub.add_parser("echo", help="print messages as they pass")
    connect_opts(echo)
    echo.add_argument("keyexpr")
    echo.add_argument("--count", type=int, help="stop after N messages")
    echo.set_defaults(fn=cmd_echo)
    pol = sub.add_parser("policy", help="query a level's policy")
    connect_opts(pol)
    pol.add_argument("robot")
    pol.add_argument("level")
    pol.add_argument("--command", type=int)
    pol.add_argument("--state", help="a state as comma-separated ints (default: all visited)")
    pol.set_defaults(fn=cmd_policy)

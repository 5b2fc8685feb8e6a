"""The ``dacs`` command line: up, run, ps, echo, policy, bench."""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from .deployment import DeploymentError, load_deployment


def _out_dir(dep, out: str | None) -> Path:
    if out:
        return Path(out)
    return Path(dep.out_base) / f"{dep.name}-{time.strftime('%Y%m%d-%H%M%S')}"


def _load(args):
    dep = load_deployment(args.file).with_overrides(seed=args.seed, ticks=args.ticks, world_file=args.world,
                                                    sets=args.sets, init_from=args.init, init_phase=args.init_phase)
    out = _out_dir(dep, args.out)
    earlier = [d for d in ("checkpoints", "trace") if (out / d).is_dir() and any((out / d).iterdir())]
    if earlier:
        # its levels would resume from those checkpoints in a world started afresh
        held = " and ".join(d + "/" for d in earlier)
        raise DeploymentError(f"--out {out}: holds an earlier run's {held}; expected a new or empty folder "
                              f"(to start from that run's learned state: --init {out})")
    out.mkdir(parents=True, exist_ok=True)
    return dep, out


def cmd_up(args) -> int:
    from .supervisor import Supervisor

    dep, out = _load(args)
    sup = Supervisor(dep, out, port=args.port, progress=not args.quiet)
    status = sup.run()
    if status == 0 and dep.report:
        from .reporting import build_report

        build_report(dep, out, wall_s=sup.wall_s)
    print(f"dacs: results in {out} (exit {status})", flush=True)
    return status


def cmd_run(args) -> int:
    from .inproc import run_inproc

    dep, out = _load(args)
    t0 = time.monotonic()
    run_inproc(dep, out, progress=not args.quiet)
    wall = time.monotonic() - t0
    if dep.report:
        from .reporting import build_report

        build_report(dep, out, wall_s=wall)
    print(f"dacs: results in {out}", flush=True)
    return 0


def _session(connect: str | None):
    from dacs_bus.service import open_client

    try:
        return open_client(connect)
    except ConnectionError as e:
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
                print(json.dumps({"key": key, **body}) if args.json else f"{key} {body}", flush=True)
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


def cmd_params(args) -> int:
    """A plugin's declared parameters: name, type, default, range, help (ROS 2's ``param describe``)."""
    from dacs_bus.params import describe
    from dacs_bus.plugin import PluginError, available_plugins, load_plugin_class

    if args.plugin is None:
        for name, ep in sorted(available_plugins().items()):
            print(f"{name:20s} {ep.value}")
        return 0
    try:
        cls = load_plugin_class(args.plugin)
    except PluginError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    rows = describe(cls.Params) if getattr(cls, "Params", None) is not None else []
    kind = next((r["default"] for r in rows if r["name"] == "learner_kind"), None)
    if kind is not None:  # an ABM: its learner's parameters too
        from services.abm.protocol import LEARNERS
        rows += describe(LEARNERS[kind][1], prefix="learner.")
    if args.json:
        print(json.dumps(rows, default=str))
        return 0
    print(f"{args.plugin}: commands {list(cls.commands)}, actions {list(cls.actions) or '(actuators)'}")
    for r in rows:
        allowed = f" {r['allowed']}" if r["allowed"] else ""
        print(f"  {r['name']} ({r['type']}{allowed}) = {json.dumps(r['default'], default=str)}\n      {r['help']}")
    if not rows:
        print("  (no declared parameters)")
    return 0


def cmd_bench(args) -> int:
    from .bench import run_benchmark

    result = run_benchmark(args.name, args)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dacs", description="Distributed Adaptive Control System")
    p.add_argument("--log-level", default="WARNING")
    sub = p.add_subparsers(dest="cmd", required=True)

    def deploy_opts(sp):
        sp.add_argument("file", help="deployment file (TOML)")
        sp.add_argument("--out", help="results folder (default: a new folder under results/)")
        sp.add_argument("--seed", type=int, help="run seed (overrides the file)")
        sp.add_argument("--ticks", type=int, help="ticks in all; phases scaled in proportion")
        sp.add_argument("--quiet", action="store_true", help="no live progress")
        sp.add_argument("--world", help="world file (TOML) to run in, instead of the deployment's")
        sp.add_argument("--set", dest="sets", action="append", default=[], metavar="LEVEL.KEY=VALUE",
                        help="override a level parameter (repeatable; VALUE is TOML)")
        sp.add_argument("--init", metavar="DIR",
                        help="start every level from the learned state of the earlier run in DIR")
        sp.add_argument("--init-phase", type=int, metavar="N",
                        help="with --init: its state at the end of phase N (0 = the first)")

    up = sub.add_parser("up", help="start a deployment, every service its own process")
    deploy_opts(up)
    up.add_argument("--port", type=int, help="router port (default: the file's, else 7447)")
    up.set_defaults(fn=cmd_up)
    run = sub.add_parser("run", help="run a deployment in one process, no bus")
    deploy_opts(run)
    run.set_defaults(fn=cmd_run)

    for name, fn, hlp in (("ps", cmd_ps, "list live services"), ("echo", cmd_echo, "print messages as they pass"),
                          ("policy", cmd_policy, "query a level's policy")):
        sp = sub.add_parser(name, help=hlp)
        sp.add_argument("--connect", help="Zenoh endpoint (default tcp/127.0.0.1:7447 or $DACS_CONNECT)")
        sp.add_argument("--json", action="store_true")
        sp.set_defaults(fn=fn)
        if name == "echo":
            sp.add_argument("keyexpr")
            sp.add_argument("--count", type=int, help="stop after N messages")
        if name == "policy":
            sp.add_argument("robot")
            sp.add_argument("level")
            sp.add_argument("--command", type=int)
            sp.add_argument("--state", help="a state as comma-separated ints (default: all visited)")

    pp = sub.add_parser("params", help="list the level plugins, or one plugin's declared parameters")
    pp.add_argument("plugin", nargs="?", help="an entry point of group dacs.levels (default: list them)")
    pp.add_argument("--json", action="store_true")
    pp.set_defaults(fn=cmd_params)

    b = sub.add_parser("bench", help="benchmarks: bus, world, learn, forage, overhead")
    b.add_argument("name", choices=["bus", "world", "learn", "forage", "overhead"])
    b.add_argument("--json", action="store_true", help="the last line printed is one JSON object")
    b.add_argument("--seeds", type=int, default=None, help="learn, forage: number of seeds (default 5, 3)")
    b.add_argument("--ticks", type=int, default=None, help="learn/overhead: ticks per run")
    b.add_argument("--n", type=int, default=2000, help="bus: round trips")
    b.add_argument("--file", default=None, help="learn: deployment file (default deploy/paper.toml)")
    b.add_argument("--world", default=None, help="learn: world file (TOML) instead of the deployment's")
    b.add_argument("--set", dest="overrides", action="append", default=[], metavar="LEVEL.KEY=VALUE",
                   help="learn: override a level parameter (repeatable)")
    b.add_argument("--all-phases", action="store_true", help="learn: run every phase, not only the first")
    b.add_argument("--frozen", action="store_true",
                   help="learn: also replay each phase's learned policy frozen, judged the same way")
    b.add_argument("--first-seed", type=int, default=1, help="learn: seeds first-seed .. first-seed+seeds-1")
    b.add_argument("--plot", default=None, metavar="FILE.png",
                   help="learn: draw the seeds' learning curves (median and quartiles per gait) into FILE.png")
    b.add_argument("--pretrain", type=int, default=8000,
                   help="forage: ticks of gait training (paper.toml's intact phase) before foraging")
    b.add_argument("--restore", type=int, default=10000,
                   help="forage: ticks of a last phase with the severe phase's actuators restored (0: none)")
    b.add_argument("--timeline", action="store_true",
                   help="overhead: also time the bus run's lockstep events (median / p90 per event)")
    b.set_defaults(fn=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        return args.fn(args)
    except DeploymentError as e:
        print(f"dacs: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

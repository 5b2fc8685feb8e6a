"""``dacs up`` (every service its own process) and ``dacs run`` (one process, no bus)."""
from __future__ import annotations

import time
from pathlib import Path

from deploy.run.deployment import DeploymentError, load_deployment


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
    from deploy.run.supervisor import Supervisor

    dep, out = _load(args)
    record = None if args.record is None else Path(args.record or out / "recording.mcap")
    sup = Supervisor(dep, out, port=args.port, progress=not args.quiet, record=record, drive=args.drive)
    if args.host is not None or dep.hosts:
        _on_host(sup, dep, args)
    status = sup.run()
    if status == 0 and dep.report and not dep.hosts:
        from deploy.reports.plugin import build_report

        build_report(dep, out, wall_s=sup.wall_s)
    print(f"dacs: results in {out} (exit {status})", flush=True)
    return status


def _on_host(sup, dep, args) -> None:
    """``--host NAME``: this machine's share of a deployment with [hosts] (deploy/run/hosts.py);
    the report needs every host's traces, so none is built here."""
    from deploy.run.hosts import check_host, check_listen, default_certs_dir

    try:
        check_host(dep, args.host)
        check_listen(dep, args.host)
        sup.on_host(args.host, Path(args.certs) if args.certs else default_certs_dir(dep))
    except ValueError as e:
        raise DeploymentError(str(e)) from None


def cmd_run(args) -> int:
    from deploy.run.inproc import run_inproc

    dep, out = _load(args)
    t0 = time.monotonic()
    run_inproc(dep, out, progress=not args.quiet)
    wall = time.monotonic() - t0
    if dep.report:
        from deploy.reports.plugin import build_report

        build_report(dep, out, wall_s=wall)
    print(f"dacs: results in {out}", flush=True)
    return 0


def deploy_opts(sp) -> None:
    """The options every command that loads a deployment file takes."""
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


def register(sub) -> None:
    up = sub.add_parser("up", help="start a deployment, every service its own process")
    deploy_opts(up)
    up.add_argument("--port", type=int, help="router port (default: the file's, else 7447)")
    up.add_argument("--drive", action="store_true",
                    help="also make a credential that may drive every robot (security/drive.json: "
                         "external controllers, tests); tools get one that only reads")
    up.add_argument("--host", metavar="NAME", help="start this host's services of a deployment with [hosts]")
    up.add_argument("--certs", metavar="DIR", help="with --host: the folder 'dacs certs' wrote, this host's "
                                                   "credentials in DIR/<host>/ (default: certs/<run name>)")
    up.add_argument("--record", nargs="?", const="", metavar="PATH.mcap",
                    help="record every bus message to MCAP (default: recording.mcap in the results folder)")
    up.set_defaults(fn=cmd_up)
    run = sub.add_parser("run", help="run a deployment in one process, no bus")
    deploy_opts(run)
    run.set_defaults(fn=cmd_run)

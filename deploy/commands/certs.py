"""``dacs certs FILE``: every host's credentials of a multi-host deployment, signed once."""
from __future__ import annotations

from pathlib import Path


def cmd_certs(args) -> int:
    from deploy.run.deployment import DeploymentError, load_deployment
    from deploy.run.hosts import default_certs_dir, make_bundles
    from deploy.run.supervisor import plan_services

    dep = load_deployment(args.file)
    if not dep.hosts:
        raise DeploymentError(f"{dep.path}: no [hosts] table; host credentials are for runs on several hosts")
    out = Path(args.out) if args.out else default_certs_dir(dep)
    bundles = make_bundles(dep, plan_services(dep, out / "unused", dep.port), out, keep_ca=args.keep_ca)
    for host, b in bundles.items():
        print(f"dacs: host {host}'s credentials in {b}/: copy it to host {host} only")
    kept = (out / "ca.key").is_file()
    print(f"dacs: the CA's key {'is kept in ' + str(out / 'ca.key') + ' (keep it on this machine)' if kept else 'is discarded'}"
          f"; signing again {'with it' if kept else 'makes a new CA: give every host its new folder'}")
    return 0


def register(sub) -> None:
    c = sub.add_parser("certs", help="sign every host's credentials of a deployment with [hosts], once")
    c.add_argument("file", help="deployment file (TOML) with a [hosts] table")
    c.add_argument("--out", help="folder (default: certs/<run name>): one subfolder per host")
    c.add_argument("--keep-ca", action="store_true",
                   help="keep the CA's key in the folder (on this machine), to sign again with the same CA")
    c.set_defaults(fn=cmd_certs)

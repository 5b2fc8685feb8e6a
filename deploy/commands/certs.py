"""``dacs certs FILE``: the certificates of a multi-host deployment's TLS links."""
from __future__ import annotations

from pathlib import Path


def cmd_certs(args) -> int:
    from ..certs import make_certs
    from ..deployment import DeploymentError, load_deployment
    from ..hosts import certificate_names, default_certs_dir

    dep = load_deployment(args.file)
    if not dep.hosts:
        raise DeploymentError(f"{dep.path}: no [hosts] table; certificates are for the links between hosts")
    names = certificate_names(dep)
    if args.host:
        unknown = sorted(set(args.host) - set(names))
        if unknown:
            raise DeploymentError(f"--host {unknown[0]}: expected one of the hosts of {dep.path}: {sorted(names)}")
        names = {h: names[h] for h in args.host}
    out = Path(args.out) if args.out else default_certs_dir(dep)
    for p in make_certs(out, names):
        print(p)
    print(f"dacs: copy {out}/ to every host (ca.key stays with whoever adds hosts: it signs their certificates)")
    return 0


def register(sub) -> None:
    c = sub.add_parser("certs", help="make the CA and per-host certificates of a deployment with [hosts]")
    c.add_argument("file", help="deployment file (TOML) with a [hosts] table")
    c.add_argument("--out", help="folder (default: certs/<run name>); an existing CA there is reused")
    c.add_argument("--host", action="append", metavar="NAME",
                   help="only this host's certificate (repeatable; default: every host)")
    c.set_defaults(fn=cmd_certs)

"""``dacs certs FILE``: the certificate authority of a multi-host deployment."""
from __future__ import annotations

from pathlib import Path


def cmd_certs(args) -> int:
    from deploy.security.certs import make_authority
    from deploy.run.deployment import DeploymentError, load_deployment
    from deploy.run.hosts import default_certs_dir

    dep = load_deployment(args.file)
    if not dep.hosts:
        raise DeploymentError(f"{dep.path}: no [hosts] table; a deployment CA is for runs on several hosts")
    out = Path(args.out) if args.out else default_certs_dir(dep)
    a = make_authority(out, dep.name)
    print(f"dacs: the CA of {dep.name} in {out}/ ({a.cert.name}, {a.key.name}); copy the folder to each of "
          f"its hosts ({', '.join(dep.hosts)}) and to nowhere else: with it a machine joins the deployment")
    return 0


def register(sub) -> None:
    c = sub.add_parser("certs", help="make the CA of a deployment with [hosts] (its hosts sign their runs with it)")
    c.add_argument("file", help="deployment file (TOML) with a [hosts] table")
    c.add_argument("--out", help="folder (default: certs/<run name>); a CA already there is kept")
    c.set_defaults(fn=cmd_certs)

"""The ``dacs`` command line. The subcommands live in :mod:`deploy.commands`,
one module per group (up/run, ps/echo/policy, params, bench, ...)."""
from __future__ import annotations

import argparse
import logging
import sys

from deploy.run.deployment import DeploymentError


def build_parser() -> argparse.ArgumentParser:
    from deploy.commands import register_all

    p = argparse.ArgumentParser(prog="dacs", description="Distributed Adaptive Control System")
    p.add_argument("--log-level", default="WARNING")
    register_all(p.add_subparsers(dest="cmd", required=True, metavar="COMMAND"))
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

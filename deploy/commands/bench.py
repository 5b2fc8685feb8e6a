"""``dacs bench NAME``: the benchmarks of :mod:`deploy.bench`."""
from __future__ import annotations

import json


def cmd_bench(args) -> int:
    result = args.bench(args)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0


def register(sub) -> None:
    from deploy.bench import register_all

    b = sub.add_parser("bench", help="benchmarks (dacs bench -h lists them)")
    register_all(b.add_subparsers(dest="bench_name", required=True, metavar="NAME"))
    b.set_defaults(fn=cmd_bench)

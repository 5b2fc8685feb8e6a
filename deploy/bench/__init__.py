"""Benchmarks behind ``dacs bench NAME``: each returns one JSON-able dict of
figures measured in one run (ratios, never timed assertions)."""
from __future__ import annotations


def run_benchmark(name: str, args) -> dict:
    if name == "bus":
        from .bus import bench_bus

        return bench_bus(n=args.n)
    if name == "world":
        from .world import bench_world

        return bench_world()
    if name == "learn":
        from .learn import bench_learn

        from pathlib import Path

        kw = {"path": Path(args.file)} if args.file else {}
        return bench_learn(seeds=args.seeds or 5, ticks=args.ticks, overrides=args.overrides,
                           all_phases=args.all_phases, first_seed=args.first_seed, world=args.world,
                           frozen=args.frozen, plot=args.plot, **kw)
    if name == "forage":
        from .forage import bench_forage

        return bench_forage(seeds=args.seeds or 3, first_seed=args.first_seed, ticks=args.ticks, pretrain=args.pretrain,
                            restore=args.restore)
    if name == "overhead":
        from .overhead import bench_overhead

        return bench_overhead(ticks=args.ticks, timeline=args.timeline)
    raise ValueError(f"unknown benchmark {name!r}")

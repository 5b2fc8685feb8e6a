"""``dacs bench overhead``: the paper deployment for a fixed number of ticks
in-process and as separate processes over the bus, same seed, in one run.

Ticks/s over the lockstep only, in both: start-up (building the world, loading
plugins, starting processes) is excluded (the bus run: the world's own timing from
tick 0 to the last; in-process: the runner's loop). ``identical_trace``: both runs wrote the same
steps.csv (and the same locomotion trace). ``timeline=True`` also times the
bus run's events (:mod:`dacs_bus.timing`): per event its median and 90th
percentile after the tick's sense went out, in ``timeline_us``.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from deploy.reports.analysis import analyse
from deploy.run.deployment import load_deployment
from deploy.run.inproc import run_inproc
from deploy.run.netutil import free_port
from deploy.run.supervisor import Supervisor

PAPER = Path(__file__).resolve().parents[1] / "paper.toml"


def bench_overhead(ticks: int | None = None, path: Path = PAPER, seed: int = 1, timeline: bool = False) -> dict:
    from dacs_bus import timing

    dep = load_deployment(path).with_overrides(seed=seed, ticks=ticks or 3000)
    with tempfile.TemporaryDirectory() as tmp:
        a, b = Path(tmp) / "inproc", Path(tmp) / "bus"
        inproc = dep.ticks / run_inproc(dep, a)["wall_s"]  # the lockstep only, as the bus's
        if timeline:
            os.environ[timing.ENV] = str(Path(tmp) / "timing")  # the services inherit it
        try:
            status = Supervisor(dep, b, port=free_port(), progress=False).run()
        finally:
            os.environ.pop(timing.ENV, None)
        if status != 0:
            raise RuntimeError(f"bus run failed with status {status}; see {b / 'logs'}")
        bus = json.loads((b / "world_stats.json").read_text())["ticks_per_s"]
        analyse(dep, a)
        analyse(dep, b)
        same_steps = (a / "steps.csv").read_bytes() == (b / "steps.csv").read_bytes()
        same_trace = all((a / "trace" / f.name).read_bytes() == f.read_bytes() for f in (b / "trace").iterdir())
        out = {"inproc_ticks_per_s": round(inproc, 1), "bus_ticks_per_s": round(bus, 1),
               "ratio": round(bus / inproc, 3), "identical_trace": bool(same_steps and same_trace),
               "ticks": dep.ticks, "seed": seed}
        if timeline:
            out["timeline_us"] = timing.summarize(Path(tmp) / "timing")
    return out


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "overhead", "the main job over the bus against in one process",
                   lambda a: bench_overhead(ticks=a.ticks, timeline=a.timeline))
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run")
    sp.add_argument("--timeline", action="store_true",
                    help="also time the bus run's lockstep events (median / p90 per event)")

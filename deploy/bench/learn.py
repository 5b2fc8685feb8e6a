"""``dacs bench learn``: ticks until all four gaits converged, over seeds.

Each seed runs the intact phase of ``deploy/paper.toml`` in-process for
``ticks`` ticks (default: the phase's own length); a gait's convergence tick
is the definition of ``services.levels.costs``; a seed's figure is the last of
its four gaits' (None if one did not converge).
"""
from __future__ import annotations

import copy
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from ..deployment import load_deployment

PAPER = Path(__file__).resolve().parents[1] / "paper.toml"


def _one(args) -> dict:
    path, seed, ticks = args
    from ..analysis import analyse
    from ..inproc import run_inproc

    dep = load_deployment(path)
    dep = copy.deepcopy(dep)
    dep.phases = dep.phases[:1]
    dep.phases[0].ticks = ticks or dep.phases[0].ticks
    dep.seed = seed
    with tempfile.TemporaryDirectory() as tmp:
        run_inproc(dep, Path(tmp))
        s = analyse(dep, Path(tmp))
    ph = next(iter(s["phases"].values()))
    return {"seed": seed, "converged_all_at_tick": ph["converged_all_at_tick"],
            "gaits": {g: v["converged_at_tick"] for g, v in ph["gaits"].items()},
            "final": {g: v["final_cost_per_step"] for g, v in ph["gaits"].items()}}


def bench_learn(seeds: int = 5, ticks: int | None = None, path: Path = PAPER, workers: int = 2) -> dict:
    jobs = [(str(path), s, ticks) for s in range(1, seeds + 1)]
    runs = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
        for r in ex.map(_one, jobs):  # progress on stderr: stdout's last line stays the JSON
            runs.append(r)
            print(f"bench learn: seed {r['seed']} ({len(runs)}/{len(jobs)}): all four converged at "
                  f"{r['converged_all_at_tick']}; per gait {r['gaits']}", file=sys.stderr, flush=True)
    t = [r["converged_all_at_tick"] for r in runs]
    done = [x for x in t if x is not None]
    return {"ticks_to_converge": t, "median": statistics.median(done) if len(done) == len(t) else None,
            "median_of_converged": statistics.median(done) if done else None,
            "converged_all": len(done) == len(t), "seeds": [r["seed"] for r in runs],
            "ticks_per_run": ticks or load_deployment(path).phases[0].ticks, "runs": runs}

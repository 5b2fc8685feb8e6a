"""Measurements behind the numbers in the docstrings: speed, gait displacement, work.

    python -m deploy.bench.physics                 # ticks/s for 1, 4, 8 robots (forward gait)
    python -m deploy.bench.physics --gaits         # displacement / yaw per gait cycle
    python -m deploy.bench.physics --work          # actuator work of typical moves (DIFFICULT_WORK_J)
    python -m deploy.bench.physics --compare world/flat.toml world/flat_anchor_no_traction.toml
                                          # ticks/s of worlds against each other, alternating rounds
    python -m deploy.bench.physics --profile world/flat_anchor_no_traction.toml
                                          # where a tick's time goes (cProfile of the trot)

Speeds are wall-clock (time.perf_counter, best of 3 runs, or in alternating rounds); the
physics itself never reads a clock.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Mapping

import numpy as np

from world.robot import H_EX, H_RT, HOLD, V_EX, V_RT
from world.scripted_gaits import GAITS
from world.sim import Simulation
from world.worldfile import WorldSpec, load_world_file

H, VE, VR, HE, HR = HOLD, V_EX, V_RT, H_EX, H_RT


def ticks_per_second(n_robots: int, ticks: int = 300, repeats: int = 3,
                     spec: WorldSpec | None = None) -> float:
    """Best-of-``repeats`` ticks/s of ``n_robots`` robots all walking the forward gait."""
    names = tuple(f"r{i}" for i in range(n_robots))
    sim = Simulation(spec, robots=names)
    best = math.inf
    try:
        for _ in range(repeats):
            sim.reset()
            t0 = time.perf_counter()
            for t in range(ticks):
                frame = GAITS["forward"][t % 4]
                sim.step({n: frame for n in names})
            best = min(best, time.perf_counter() - t0)
    finally:
        sim.close()
    return ticks / best


def alternating_ticks_per_s(specs: Mapping[str, WorldSpec | None], ticks: int = 300, rounds: int = 4,
                            gait: str = "forward") -> dict[str, float]:
    """Ticks/s of one robot walking ``gait`` in each world of ``specs`` (name -> spec),
    measured in alternating rounds: A B, B A, A B, ... (each round restarts each world
    with :meth:`Simulation.reset`), each world's total ticks over its total time. On a
    shared machine the load changes within seconds; this way it weighs on all alike."""
    sims = {name: Simulation(spec) for name, spec in specs.items()}
    spent = dict.fromkeys(sims, 0.0)
    frames = GAITS[gait]
    try:
        for sim in sims.values():  # warm-up: the first ticks in a process run slower
            for t in range(20):
                sim.step({"r0": frames[t % len(frames)]})
        order = list(sims)
        for rnd in range(rounds):
            for name in order if rnd % 2 == 0 else order[::-1]:
                sim = sims[name]
                sim.reset()
                t0 = time.perf_counter()
                for t in range(ticks):
                    sim.step({"r0": frames[t % len(frames)]})
                spent[name] += time.perf_counter() - t0
    finally:
        for sim in sims.values():
            sim.close()
    return {name: rounds * ticks / spent[name] for name in sims}


def profile_tick(spec: WorldSpec | None = None, ticks: int = 300, top: int = 25, gait: str = "forward") -> str:
    """cProfile of ``ticks`` ticks of one robot walking ``gait``: the ``top`` functions
    by own time (a profiler's cost per call inflates the Python parts)."""
    import cProfile
    import io
    import pstats

    frames = GAITS[gait]
    with Simulation(spec) as sim:
        for t in range(20):
            sim.step({"r0": frames[t % len(frames)]})
        prof = cProfile.Profile()
        prof.enable()
        for t in range(ticks):
            sim.step({"r0": frames[t % len(frames)]})
        prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def gait_cycles(cycles: int = 6, spec: WorldSpec | None = None) -> dict[str, np.ndarray]:
    """Per gait: array (cycles-1, 3) of [forward m, lateral m, yaw rad] per 4-frame cycle,
    the first (start-up) cycle dropped."""
    sim = Simulation(spec)
    out = {}
    try:
        for name, gait in GAITS.items():
            sim.reset()
            motion = [sim.step({"r0": gait[t % 4]})["r0"]["motion"] for t in range(4 * cycles)]
            out[name] = np.asarray(motion[4:]).reshape(-1, 4, 3).sum(axis=1)
    finally:
        sim.close()
    return out


# (label, actions before, measured action) from the start pose (all feet down, legs 0, 2
# rear, 1, 3 front)
WORK_CASES = [
    ("hold, all feet down", [], [H, H, H, H]),
    ("easy: lift one foot", [], [VR, H, H, H]),
    ("easy: lower one foot", [[VR, H, H, H]], [VE, H, H, H]),
    ("easy: swing one leg in the air", [[VR, H, H, H]], [HE, H, H, H]),
    ("easy: swing a diagonal pair in the air", [[VR, H, VR, H]], [HE, H, HE, H]),
    ("easy: lift a diagonal pair", [], [VR, H, VR, H]),
    ("hard: drag one loaded leg (4 feet down)", [], [HE, H, H, H]),
    ("hard: drag one loaded leg (4 feet down), other leg", [], [H, HR, H, H]),
    ("hard: drag a diagonal pair (4 feet down)", [], [HE, HR, HE, HR]),
    ("hard: push with a pair, other pair down", [], [H, HR, H, HR]),
    ("hard: four legs twist (4 feet down)", [], [HR, HE, HE, HR]),
    ("hard: stand up from the belly", [[VR, VR, VR, VR]], [VE, VE, VE, VE]),
    ("gait: stance pair pushes the body", [[VR, H, VR, H], [HE, H, HE, H], [VE, H, VE, H],
                                           [H, VR, H, VR]], [HR, H, HR, H]),
]


def work_table(spec: WorldSpec | None = None) -> list[tuple[str, float]]:
    """Work (J) of single ticks: WORK_CASES, then the mean of each scripted gait frame."""
    sim = Simulation(spec)
    rows = []
    try:
        for label, pre, act in WORK_CASES:
            sim.reset()
            for a in pre:
                sim.step({"r0": a})
            rows.append((label, sim.step({"r0": act})["r0"]["work"]))
        for name, gait in GAITS.items():
            sim.reset()
            w = [sim.step({"r0": gait[t % 4]})["r0"]["work"] for t in range(24)]
            per_frame = np.asarray(w[4:]).reshape(-1, 4).mean(axis=0)
            for i, x in enumerate(per_frame):
                rows.append((f"gait {name} frame {i + 1}", float(x)))
    finally:
        sim.close()
    return rows


def random_work(ticks: int = 4000, seed: int = 1) -> np.ndarray:
    """Work (J) of ``ticks`` ticks of uniformly random actions (reset after belly contact)."""
    rng = np.random.default_rng(seed)
    sim = Simulation()
    w = []
    try:
        for _ in range(ticks):
            o = sim.step({"r0": [int(a) for a in rng.integers(0, 5, 4)]})["r0"]
            w.append(o["work"])
            if o["belly_contact"] and rng.random() < 0.1:
                sim.reset()
    finally:
        sim.close()
    return np.asarray(w)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.bench.physics", description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="1,4,8", help="comma-separated robot counts")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--gaits", action="store_true", help="displacement per gait cycle")
    ap.add_argument("--work", action="store_true", help="actuator work of typical moves")
    ap.add_argument("--compare", nargs="+", metavar="WORLD.toml",
                    help="ticks/s of one robot trotting in each world, in alternating rounds")
    ap.add_argument("--rounds", type=int, default=4, help="--compare: rounds")
    ap.add_argument("--profile", metavar="WORLD.toml", help="cProfile of the trot in this world")
    args = ap.parse_args(argv)
    if args.compare:
        tps = alternating_ticks_per_s({f: load_world_file(f) for f in args.compare}, args.ticks, args.rounds)
        first = tps[args.compare[0]]
        for f, v in tps.items():
            print(f"{f:45s} {v:7.1f} ticks/s  x{v / first:.3f} of the first")
        return
    if args.profile:
        print(profile_tick(load_world_file(args.profile), args.ticks))
        return
    if args.gaits:
        for name, cyc in gait_cycles().items():
            print(f"{name:8s} forward {100 * cyc[:, 0].mean():6.2f} cm/cycle "
                  f"[{100 * cyc[:, 0].min():6.2f}, {100 * cyc[:, 0].max():6.2f}]  "
                  f"yaw {math.degrees(cyc[:, 2].mean()):6.1f} deg/cycle "
                  f"[{math.degrees(cyc[:, 2].min()):6.1f}, {math.degrees(cyc[:, 2].max()):6.1f}]")
        return
    if args.work:
        for label, w in work_table():
            print(f"{label:52s} {w:6.3f} J")
        rw = random_work()
        q = np.quantile(rw, [0.1, 0.25, 0.5, 0.75, 0.9])
        print("random actions, 4000 ticks: quantiles 10/25/50/75/90 % = "
              + " ".join(f"{x:.3f}" for x in q) + " J")
        return
    base = None
    for n in (int(x) for x in args.robots.split(",")):
        tps = ticks_per_second(n, args.ticks)
        per_robot = 1.0 / (tps * n)
        base = base or per_robot
        print(f"{n:2d} robots: {tps:7.1f} ticks/s  {tps * n:7.1f} robot-ticks/s  "
              f"cost per robot-tick {1e3 * per_robot:.3f} ms (x{per_robot / base:.2f} of 1 robot)")


if __name__ == "__main__":
    main()

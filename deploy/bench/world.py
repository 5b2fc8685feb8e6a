"""``dacs bench world``: physics speed, multi-robot scaling, and the world over
the bus against the physics alone, in one run.

* ``physics_ticks_per_s``: one robot walking the scripted forward gait;
* ``robot_ticks_per_s``: robot-ticks/s with 1, 4 and 8 robots in one world;
* ``scaling_cost_ratio_8_vs_1``: cost per robot-tick at 8 robots / at 1;
* ``bus_vs_physics_ratio``: ticks/s of the world service in lockstep with a
  scripted controller in another process, over ticks/s of the physics alone.
  The two are measured in alternating rounds (physics, bus, physics, bus...)
  and each is total ticks over total time, so a change of the machine's load
  during the run weighs on both alike.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from dacs_bus import keys
from dacs_bus.config import BusConfig, router_config

from ..netutil import free_port


def _physics(n_robots: int, ticks: int) -> float:
    from world import Simulation
    from world.scripted_gaits import GAITS

    names = tuple(f"r{i}" for i in range(n_robots))
    sim = Simulation(robots=names)
    gait = GAITS["forward"]
    try:
        t0 = time.perf_counter()
        for t in range(ticks):
            sim.step({r: gait[t % len(gait)] for r in names})
        return n_robots * ticks / (time.perf_counter() - t0)
    finally:
        sim.close()


def _over_bus(ticks: int) -> float:
    from world.scripted_gaits import GAITS
    from world.service import Phase, WorldService, WorldServiceSpec

    port = free_port()
    router = zenoh.open(router_config(port).to_zenoh())
    bus = BusConfig(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
    spec = {"kind": "level", "name": "r0.locomotion", "bus": bus.to_dict(), "log_level": "WARNING",
            "level": {"robot": "r0", "level": "locomotion", "plugin": "scripted",
                      "params": {"script": GAITS["forward"]}, "seed": 0}}
    child = subprocess.Popen([sys.executable, "-m", "deploy.launch", json.dumps(spec)])
    try:
        with tempfile.TemporaryDirectory() as tmp:
            w = WorldService(WorldServiceSpec(phases=[Phase("bench", ticks)], out_dir=tmp,
                                              await_alive=[keys.alive("r0", "locomotion")]), bus)
            try:
                w.open()
                w.main()
            finally:
                w.on_stop()
                w.close()
            return json.loads((Path(tmp) / "world_stats.json").read_text())["ticks_per_s"]
    finally:
        child.terminate()
        child.wait(timeout=10)
        router.close()


def bench_world(ticks: int = 2000, rounds: int = 4) -> dict:
    _physics(1, 200)  # warm-up: the first simulation in a process runs slower
    per = max(100, ticks // rounds)
    t_phys = t_bus = 0.0
    for _ in range(rounds):
        t_phys += per / _physics(1, per)
        t_bus += per / _over_bus(per)
    physics, bus = rounds * per / t_phys, rounds * per / t_bus
    rt = {str(n): round(_physics(n, max(200, ticks // n)), 1) for n in (1, 4, 8)}
    return {"physics_ticks_per_s": round(physics, 1), "robot_ticks_per_s": rt,
            "scaling_cost_ratio_8_vs_1": round(rt["1"] / rt["8"], 3),
            "bus_ticks_per_s": round(bus, 1), "bus_vs_physics_ratio": round(bus / physics, 3), "ticks": ticks}

"""The in-process runner behind ``dacs run``: the same world and level plugins
chained by direct calls, no bus.

It follows the lockstep of ``dacs_bus.lockstep`` exactly (levels top-down per
tick, the level below's report of the previous tick, faults at a phase's
first tick), so a seed gives the same trace files as ``dacs up``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from dacs_bus.level_core import LevelCore
from dacs_bus.lockstep import phase_at
from dacs_bus.plugin import LevelInputs, load_plugin_class

from .deployment import Deployment


def build_cores(dep: Deployment, out: Path | None) -> dict[str, list[LevelCore]]:
    """Per robot, its levels' cores, bottom first."""
    cores = {}
    for robot in dep.robots:
        if robot.external_controller:
            raise ValueError(f"robot {robot.name}: an external controller needs the bus (dacs up)")
        cores[robot.name] = [
            LevelCore(load_plugin_class(lv.plugin)(lv.params, dep.level_seed(robot.name, lv)), robot.name, lv.name,
                      out, dep.checkpoint_every)
            for lv in robot.levels
        ]
    return cores


def run_inproc(dep: Deployment, out: Path | None, progress: bool = False, sim=None) -> dict:
    from world import Simulation, load_world_file

    if sim is None:
        spec = load_world_file(dep.world_file) if dep.world_file else None
        sim = Simulation(spec, robots=tuple(r.name for r in dep.robots), seed=dep.seed)
    cores = build_cores(dep, out)
    phase_ticks = [p.ticks for p in dep.phases]
    readings = {r.name: sim.readings(r.name) for r in dep.robots}
    reports = {r.name: {} for r in dep.robots}  # level -> report of the previous tick
    last_phase, t0, shown = -1, time.monotonic(), 0.0
    try:
        for t in range(dep.ticks):
            phase = phase_at(phase_ticks, t)
            if phase != last_phase:
                for f in dep.phases[phase].faults:
                    sim.set_fault(f["robot"], f["leg"], f["direction"], f["disabled"])
                last_phase = phase
            acts = {}
            for robot in dep.robots:
                levels = cores[robot.name]
                cmd, now = None, {}
                for i in range(len(levels) - 1, -1, -1):
                    below = levels[i - 1].level if i > 0 else None
                    inputs = LevelInputs(tick=t, phase=phase, sense=readings[robot.name],
                                         command=None if cmd is None else cmd[0],
                                         r_g=0.0 if cmd is None else cmd[1],
                                         performed=False if cmd is None else cmd[2],
                                         verdicts=() if cmd is None else cmd[3],
                                         report_below=reports[robot.name].get(below) if below else None)
                    o = levels[i].tick(inputs)
                    levels[i].finish(inputs)
                    now[levels[i].level] = float(o.report)
                    if i == 0:
                        acts[robot.name] = [int(a) for a in o.action]
                    else:
                        cmd = (int(o.action), float(o.r_g_below), bool(o.performed_below),
                               tuple(bool(v) for v in o.verdicts_below))
                    if progress and i == 0 and o.telemetry.get("progress") and time.monotonic() - shown > 1.0:
                        shown = time.monotonic()
                        el = shown - t0
                        sys.stdout.write(f"\rtick {t + 1}/{dep.ticks} | {(t + 1) / el:.0f} ticks/s | "
                                         f"{robot.name}: {o.telemetry['progress']}".ljust(120)[:200])
                        sys.stdout.flush()
                reports[robot.name] = now
            readings = sim.step(acts)
    finally:
        for levels in cores.values():
            for c in levels:
                c.close()
        if progress:
            print()
    return {"ticks": dep.ticks, "wall_s": time.monotonic() - t0}

"""The in-process runner behind ``dacs run``: the same world and level plugins
chained by direct calls, no bus.

It follows the lockstep of ``dacs_bus.plugin`` exactly (per tick every level
steps on the command its above chose the tick before and on the level below's
report of the previous tick, then learns from its above's judgement of this
tick; faults at a phase's first tick), so a seed gives the same trace files as
``dacs up``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from dacs_bus.level_core import LevelCore
from dacs_bus.lockstep import phase_at
from dacs_bus.plugin import Judgement, LevelInputs, load_plugin_class

from .deployment import Deployment


def build_cores(dep: Deployment, out: Path | None) -> dict[str, list[LevelCore]]:
    """Per robot, its levels' cores, bottom first."""
    cores = {}
    for robot in dep.robots:
        if robot.external_controller:
            raise ValueError(f"robot {robot.name}: an external controller needs the bus (dacs up)")
        cores[robot.name] = [
            LevelCore(load_plugin_class(lv.plugin)(lv.params, dep.level_seed(robot.name, lv)), robot.name, lv.name,
                      out, dep.checkpoint_every, init_from=dep.init_checkpoint(robot.name, lv.name))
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
    reports = {r.name: {} for r in dep.robots}  # level -> its report of the previous tick
    commands = {r.name: {} for r in dep.robots}  # level -> the command its above chose the previous tick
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
                levels = cores[robot.name]  # bottom first
                cmds, reps = commands[robot.name], reports[robot.name]
                outs = []
                for i, core in enumerate(levels):
                    below = levels[i - 1].level if i > 0 else None
                    outs.append(core.tick(LevelInputs(tick=t, phase=phase, sense=readings[robot.name],
                                                      command=cmds.get(core.level),
                                                      report_below=reps.get(below) if below else None)))
                acts[robot.name] = [int(a) for a in outs[0].action]
                for i in range(len(levels) - 1, -1, -1):  # top-down, as the judgements go
                    above = outs[i + 1] if i + 1 < len(levels) else None
                    row = levels[i].finish(None if above is None else Judgement(
                        r_g=float(above.r_g_below), performed=bool(above.performed_below),
                        verdicts=tuple(bool(v) for v in above.verdicts_below)))
                    if i > 0:
                        cmds[levels[i - 1].level] = int(outs[i].action)
                    if progress and i == 0 and row.get("progress") and time.monotonic() - shown > 1.0:
                        shown = time.monotonic()
                        el = shown - t0
                        sys.stdout.write(f"\rtick {t + 1}/{dep.ticks} | {(t + 1) / el:.0f} ticks/s | "
                                         f"{robot.name}: {row['progress']}".ljust(120)[:200])
                        sys.stdout.flush()
                reports[robot.name] = {core.level: float(o.report) for core, o in zip(levels, outs)}
            readings = sim.step(acts)
    finally:
        for levels in cores.values():
            for c in levels:
                c.close()
        if progress:
            print()
    return {"ticks": dep.ticks, "wall_s": time.monotonic() - t0}

"""The in-process runner behind ``dacs run``: the same world and level plugins
chained in memory, no bus.

Each level runs in its :class:`~dacs_bus.stepper.LevelStepper`, the lockstep
the bus runtime runs too, and the runner passes the very messages the bus
would carry (``sense``, ``cmd``, ``report``) between them: per tick the
phase's faults (:func:`~dacs_bus.lockstep.faults_at`, as the world service),
then per robot its levels step bottom first (each on the command its above
chose the tick before and on the report of its below of the previous tick),
the bottom's ``act`` goes to the world, and each level learns from its
above's ``cmd`` of the tick; at the end of the tick the levels that share
(``[sharing]``) hand their ``share`` to their peers, merged before the next
tick. So a seed gives the same trace files as ``dacs up``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from dacs_bus.codec import Sense
from dacs_bus.level_core import LevelCore
from dacs_bus.lockstep import faults_at, phase_at
from dacs_bus.plugin import build_plugin
from dacs_bus.stepper import Learned, LevelStepper, SharePlan, Stepped

from dacs_bus.collective_runtime import build_collectives, step_inproc

from deploy.run.deployment import Deployment


def build_steppers(dep: Deployment, out: Path | None) -> dict[str, list[LevelStepper]]:
    """Per robot, its levels' steppers, bottom first."""
    steppers = {}
    for robot in dep.robots:
        if robot.external_controller:
            raise ValueError(f"robot {robot.name}: an external controller needs the bus (dacs up)")
        names = [lv.name for lv in robot.levels]
        steppers[robot.name] = [
            LevelStepper(LevelCore(build_plugin(lv.plugin, lv.params, dep.level_seed(robot.name, lv)),
                                   robot.name, lv.name, out, dep.checkpoint_every,
                                   init_from=dep.init_checkpoint(robot.name, lv.name)),
                         above=names[i + 1] if i + 1 < len(names) else dep.above_top(robot.name), below=names[i - 1] if i else None,
                         sharing=share_plan(dep, robot.name, lv.name), start_tick=dep.start_tick(robot.name))
            for i, lv in enumerate(robot.levels)
        ]
    return steppers


def share_plan(dep: Deployment, robot: str, level: str) -> SharePlan | None:
    """The stepper's sharing of a level, from the deployment's ``[sharing]``."""
    plan = dep.share_plan(robot, level)
    return None if plan is None else SharePlan(plan[0], tuple(plan[1]))


def _advance(st: LevelStepper, kind: type, t: int):
    ev = st.advance()
    if not isinstance(ev, kind):  # every input of the tick is in: only a broken chain gets here
        raise RuntimeError(f"{st.name}: tick {t}: expected to be {kind.__name__.lower()}, "
                           f"but it waits for {st.missing()}")
    return ev


def run_inproc(dep: Deployment, out: Path | None, progress: bool = False, sim=None) -> dict:
    from world import Simulation, load_world_file

    if sim is None:
        spec = load_world_file(dep.world_file) if dep.world_file else None
        sim = Simulation(spec, robots=tuple(r.name for r in dep.robots), seed=dep.seed)
    steppers = build_steppers(dep, out)
    collectives = build_collectives(dep, out)  # [[collective]]: levels above several robots
    phase_ticks = [p.ticks for p in dep.phases]
    readings = {r.name: sim.readings(r.name) for r in dep.robots}
    t0, shown = time.monotonic(), 0.0
    try:
        for t in range(dep.ticks):
            for f in faults_at(dep.phases, t):
                sim.set_fault(f["robot"], f["leg"], f["direction"], f["disabled"])
            phase = phase_at(phase_ticks, t)
            for c in collectives:  # first: the robots' top levels learn tick t from its cmd(t)
                for name, cmd in step_inproc(c, t, phase, readings).items():
                    steppers[name][-1].put(cmd)
            acts, shares = {}, []
            for robot in dep.robots:
                levels = steppers[robot.name]  # bottom first
                sense = Sense(tick=t, robot=robot.name, phase=phase, readings=readings[robot.name])
                for i, st in enumerate(levels):
                    st.put(sense)
                    stepped = _advance(st, Stepped, t)
                    if i == 0:
                        acts[robot.name] = stepped.down.action
                    else:
                        levels[i - 1].put(stepped.down)  # the below's command for t+1, its judgement of t
                    if i + 1 < len(levels):
                        levels[i + 1].put(stepped.report)
                for i in range(len(levels) - 1, -1, -1):  # top-down, as the judgements go
                    learned = _advance(levels[i], Learned, t)
                    row = learned.row
                    if learned.share is not None:
                        shares.append((levels[i].level, learned.share))
                    if progress and i == 0 and row.get("progress") and time.monotonic() - shown > 1.0:
                        shown = time.monotonic()
                        el = shown - t0
                        sys.stdout.write(f"\rtick {t + 1}/{dep.ticks} | {(t + 1) / el:.0f} ticks/s | "
                                         f"{robot.name}: {row['progress']}".ljust(120)[:200])
                        sys.stdout.flush()
            for level, share in shares:  # the exchange at the end of the tick
                for name, levels in steppers.items():
                    for st in levels:
                        if st.level == level and name != share.robot:
                            st.put(share)
            readings = sim.step(acts)
    finally:
        for c in collectives:
            c.close()
        for levels in steppers.values():
            for st in levels:
                st.close()
        if progress:
            print()
    return {"ticks": dep.ticks, "wall_s": time.monotonic() - t0}

"""``dacs bench trot_probe CKPT``: what a learned locomotion ABM thinks of the hand-written trot.

Walks the trots of :mod:`world.scripted_gaits` in the deployment's world (intact body, the
robot's start pose) and, at every tick, reads the learned level of checkpoint ``CKPT``
(e.g. ``RUN/checkpoints/r0.locomotion.phase0.ckpt``, the end of the intact phase): is the
state the trot passes through one the learner knows, has it ever tried the trot's action
there (the pruned equivalent: a command to the end an actuator already sits at is a hold),
and by how much does its greedy action's evaluation exceed the trot action's. A trot action
never tried and scored below the greedy one says the learner did not find the trot by
exploring; one tried and valued below says its evaluations prefer what it walks.
"""
from __future__ import annotations

import statistics
from pathlib import Path

from deploy.bench.learn import PAPER


def probe(ckpt: Path, path: Path = PAPER, ticks: int = 200) -> dict:
    from dacs_bus.checkpoint import load_checkpoint
    from dacs_bus.readings import Readings
    from deploy.run.deployment import load_deployment
    from services.abm.actions import encode_action
    from services.levels.locomotion import LocomotionLevel, pruned_equivalent
    from services.levels.progress import MODES
    from world import Simulation, load_world_file
    from world.scripted_gaits import GAITS

    dep = load_deployment(path)
    bottom = dep.robots[0].levels[0]
    state = load_checkpoint(ckpt)[0]["plugin"]
    level = LocomotionLevel(bottom.params, state["abm"]["learner"]["seed"])   # the run's seed, whichever it was
    level.load_state_dict(state)
    if level.abm.faults:
        raise ValueError(f"{ckpt}: learned under faults {level.abm.faults}; the probe walks the intact body")
    if level.cfg.learner_kind != "hybrid" or level.cfg.state_features != "posture":
        raise ValueError(f"{ckpt}: the probe reads posture states and the hybrid learner's tried pairs")
    learner = level.abm.learner
    spec = load_world_file(dep.world_file) if dep.world_file else None
    out = {"checkpoint": str(ckpt), "ticks": ticks, "gaits": {}}
    for c, mode in enumerate(MODES):
        with Simulation(spec, robots=("r0",), seed=dep.seed) as sim:
            readings = sim.step({"r0": [0, 0, 0, 0]})["r0"]
            known = tried = 0
            gaps, gaps_tried = [], []
            for t in range(ticks):
                frame = GAITS[mode][t % 4]
                s = level.classify(Readings.from_wire(readings))
                if s in learner.visited_states(c):
                    known += 1
                    u = encode_action(pruned_equivalent(frame, s))
                    ev = learner.evaluations(c, s)
                    gap = float(ev[learner.greedy(c, s)] - ev[u])
                    gaps.append(gap)
                    if learner.tried(c, s)[u] > 0:
                        tried += 1
                        gaps_tried.append(gap)
                readings = sim.step({"r0": frame})["r0"]
        out["gaits"][mode] = {"states_known": known, "trot_action_tried": tried,
                              "greedy_minus_trot": round(statistics.median(gaps), 3) if gaps else None,
                              "greedy_minus_trot_tried": round(statistics.median(gaps_tried), 3) if gaps_tried else None}
    return out


def _run(a) -> dict:
    return probe(Path(a.checkpoint), Path(a.file) if a.file else PAPER, a.ticks)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "trot_probe", "what a learned locomotion ABM thinks of the hand-written trot", _run)
    sp.add_argument("checkpoint", help="a locomotion checkpoint, e.g. RUN/checkpoints/r0.locomotion.phase0.ckpt")
    sp.add_argument("--file", default=None, help="the deployment it was learned in (default deploy/paper.toml)")
    sp.add_argument("--ticks", type=int, default=200, help="ticks of each trot")

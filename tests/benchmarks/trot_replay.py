"""Replay the hand-written trot into a learned locomotion ABM (issue "Locomotion as good as the trot").

Hypothesis: the learned gaits are a slow optimum because the trot's actions are never tried
(``dacs bench trot_probe``), not because the learner's evaluations would prefer its own gaits.
Refuted if, after the trot's transitions have been learned from, the greedy actions in the
trot's postures are still not the trot's, or the gaits walked afterwards are no cheaper.

For each seed: the main job's intact phase (8,000 ticks), then ``--force`` ticks from its
checkpoint in which every posture the trot passes through gets the trot's action (learning
on, judged by the drive as always; other postures as learned), then ``--after`` ticks
unforced; the same two continuations without forcing are the control. Prints per seed and gait:
the share of the trot's postures whose greedy action is the trot's, and the late cost per
step after, forced against control.

    .venv/bin/python tests/benchmarks/trot_replay.py --seeds 1 2 3 [--force 1600] [--after 1600] [--set ...]
"""
from __future__ import annotations

import argparse
import csv
import json
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "deploy" / "paper.toml"


def trot_actions(level, dep) -> dict[int, dict]:
    """Per command, posture state -> the trot's (pruned-equivalent) action there."""
    from dacs_bus.readings import Readings
    from services.abm.actions import encode_action
    from services.levels.locomotion import pruned_equivalent
    from services.levels.progress import MODES
    from world import Simulation, load_world_file
    from world.scripted_gaits import GAITS

    spec = load_world_file(dep.world_file)
    out = {}
    for c, mode in enumerate(MODES):
        table = {}
        with Simulation(spec, robots=("r0",), seed=dep.seed) as sim:
            readings = sim.step({"r0": [0, 0, 0, 0]})["r0"]
            for t in range(40):
                frame = GAITS[mode][t % 4]
                s = level.classify(Readings.from_wire(readings))
                table.setdefault(s, encode_action(pruned_equivalent(frame, s)))
                readings = sim.step({"r0": frame})["r0"]
        out[c] = table
    return out


def _late_cost(run: Path, phase_ticks: int) -> dict:
    from services.levels.progress import MODES

    with open(run / "steps.csv", newline="") as f:
        steps = [r for r in csv.DictReader(f) if int(r["tick"]) >= phase_ticks // 2]
    return {m: round(statistics.mean(float(r["cost"]) for r in steps if r["command"] == m), 2)
            if any(r["command"] == m for r in steps) else None for m in MODES}


def one(args) -> dict:
    seed, force, after, tmp, sets = args
    from dacs_bus.checkpoint import load_checkpoint
    from deploy.run.deployment import load_deployment
    from deploy.reports.analysis import analyse
    from deploy.run.inproc import run_inproc
    from services.abm.hybrid import HybridLearner
    from services.levels.locomotion import LocomotionLevel

    tmp = Path(tmp) / f"s{seed}"
    dep = load_deployment(PAPER).with_overrides(seed=seed, sets=sets)
    params = next(lv.params for lv in dep.robots[0].levels if lv.name == "locomotion")
    intact = dep.phases[0]
    learned = dep.with_overrides()
    learned.phases = [intact]
    run_inproc(learned, tmp / "learned")
    state = load_checkpoint(tmp / "learned" / "checkpoints" / "r0.locomotion.ckpt")[0]["plugin"]
    probe = LocomotionLevel(params, state["abm"]["learner"]["seed"])
    probe.load_state_dict(state)
    trot = trot_actions(probe, dep)

    def cont(name: str, ticks: int, init: Path, forced: bool) -> Path:
        d = dep.with_overrides(init_from=str(init))
        d.phases = [type(intact)(name, ticks, [])]
        act = HybridLearner.act
        if forced:
            def act_trot(self, command, s, *, afresh=False):
                u = trot.get(int(command), {}).get(s)
                return act(self, command, s, afresh=afresh) if u is None else u
            HybridLearner.act = act_trot
        try:
            run_inproc(d, tmp / name)
        finally:
            HybridLearner.act = act
        analyse(d, tmp / name)   # steps.csv
        return tmp / name

    forced = cont("forced", force, tmp / "learned", True)
    after_forced = cont("after_forced", after, forced, False)
    control = cont("control_after", after, cont("control", force, tmp / "learned", False), False)
    st = load_checkpoint(forced / "checkpoints" / "r0.locomotion.ckpt")[0]["plugin"]
    lv = LocomotionLevel(params, st["abm"]["learner"]["seed"])
    lv.load_state_dict(st)
    share = {}
    for c, table in trot.items():
        share[c] = round(sum(lv.abm.learner.greedy(c, s) == u for s, u in table.items()) / len(table), 2)
    return {"seed": seed, "greedy_is_trot": share, "late_cost_after_forced": _late_cost(after_forced, after),
            "late_cost_control": _late_cost(control, after)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--force", type=int, default=1600)
    ap.add_argument("--after", type=int, default=1600)
    ap.add_argument("--tmp", default="/tmp/trot_replay")
    ap.add_argument("--set", action="append", default=[], metavar="LEVEL.KEY=VALUE",
                    help="override a level parameter of deploy/paper.toml (repeatable)")
    a = ap.parse_args()
    with ProcessPoolExecutor(2) as ex:
        for r in ex.map(one, [(s, a.force, a.after, a.tmp, a.set) for s in a.seeds]):
            print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()

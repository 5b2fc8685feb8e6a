"""From a run's locomotion trace to steps.csv, transitions.csv and summary.json.

Pure functions of the trace files, so ``dacs up`` and ``dacs run`` produce the
same outputs from the same trace, and a test can check them against each other.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

from services.levels.costs import StepCounter, converged_at
from services.levels.gait_drive import MODES

from .deployment import Deployment


def read_trace(path: Path) -> list[dict]:
    """Trace rows by tick; a tick written twice (a level killed mid-tick, then
    resumed) keeps its last row."""
    rows: dict[int, dict] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows[int(r["tick"])] = r
    return [rows[t] for t in sorted(rows)]


def steps_from_trace(rows: list[dict]) -> list[dict]:
    """Performed steps: tick, phase, command, cost, ticks, transition flag."""
    counter = StepCounter()
    out = []
    for r in rows:
        judged = int(r["judged"])
        if judged < 0:
            counter = StepCounter()  # no transition (start, reset or resume): start afresh
            continue
        st = counter.feed(int(r["tick"]), judged, float(r["r_t"]), r["performed"] == "1")
        if st is not None:
            out.append({"tick": st.tick, "phase": int(r["phase"]), "command": MODES[st.command],
                        "cost": round(st.cost, 6), "ticks": st.ticks, "transition": st.first_after_switch})
    return out


def write_steps(out: Path, steps: list[dict]) -> None:
    cols = ["tick", "phase", "command", "cost", "ticks"]
    for name, rows in (("steps.csv", steps), ("transitions.csv", [s for s in steps if s["transition"]])):
        with open(out / name, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            for s in rows:
                w.writerow([s[c] for c in cols])


def summarize(dep: Deployment, steps: list[dict], wall_s: float | None) -> dict:
    starts, acc = [], 0
    for p in dep.phases:
        starts.append(acc)
        acc += p.ticks
    phases = {}
    for i, p in enumerate(dep.phases):
        gaits = {}
        for m in MODES:
            mine = [s for s in steps if s["phase"] == i and s["command"] == m]
            ticks = [s["tick"] - starts[i] for s in mine]
            costs = [s["cost"] for s in mine]
            tail = costs[-max(20, -(-len(costs) // 5)):] if costs else []
            gaits[m] = {"steps": len(mine), "converged_at_tick": converged_at(ticks, costs),
                        "final_cost_per_step": round(sum(tail) / len(tail), 3) if tail else None}
        trans = [s["cost"] for s in steps if s["phase"] == i and s["transition"]]
        q = max(1, len(trans) // 4)
        phases[p.name] = {
            "start_tick": starts[i], "ticks": p.ticks, "faults": p.faults, "gaits": gaits,
            "all_converged": all(g["converged_at_tick"] is not None for g in gaits.values()),
            "converged_all_at_tick": max((g["converged_at_tick"] for g in gaits.values()
                                          if g["converged_at_tick"] is not None), default=None)
            if all(g["converged_at_tick"] is not None for g in gaits.values()) else None,
            "transitions": {"count": len(trans),
                            "early_mean_cost": round(sum(trans[:q]) / q, 3) if trans else None,
                            "late_mean_cost": round(sum(trans[-q:]) / q, 3) if trans else None},
        }
    ticks = dep.ticks
    return {"deployment": dep.name, "seed": dep.seed, "ticks": ticks,
            "wall_s": None if wall_s is None else round(wall_s, 2),
            "ticks_per_s": None if not wall_s else round(ticks / wall_s, 1),
            "steps": len(steps), "phases": phases}


def analyse(dep: Deployment, out: Path, wall_s: float | None = None, robot: str | None = None,
            level: str = "locomotion") -> dict:
    robot = robot or dep.robots[0].name
    steps = steps_from_trace(read_trace(out / "trace" / f"{robot}.{level}.csv"))
    write_steps(out, steps)
    summary = summarize(dep, steps, wall_s)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary

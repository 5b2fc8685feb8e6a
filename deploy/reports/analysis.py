"""From a run's locomotion trace to steps.csv, transitions.csv and summary.json.

Pure functions of the trace files, so ``dacs up`` and ``dacs run`` produce the
same outputs from the same trace, and a test can check them against each other.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from services.abm.costs import StepCounter, converged_at, final_cost
from services.levels.gait_drive import MODES

from deploy.run.deployment import Deployment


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


def find_cycle(rows: list[dict], max_cycle: int = 16, repeats: int = 3) -> tuple[int, int] | None:
    """The latest stretch of ``rows`` made of ``repeats`` identical cycles of
    (state, action) with a performed step in each of them, the shortest cycle
    at that place: (period P, index of the first row of its last cycle), or
    None. (A repeating loop without steps, a stall, is not a gait.)"""
    seq = [(r["state"], r["action"]) for r in rows]
    # row i's action led to row i + 1, whose "performed" is the drive's verdict on it
    step = [i + 1 < len(rows) and rows[i + 1]["performed"] == "1" for i in range(len(rows))]
    for end in range(len(seq), 0, -1):
        for p in range(1, max_cycle + 1):
            start = end - repeats * p
            if start < 0:
                break
            tail = seq[start:end]
            if all(any(step[start + k * p: start + (k + 1) * p]) for k in range(repeats)) and \
                    all(tail[i] == tail[i + p] for i in range(len(tail) - p)):
                return p, end - p
    return None


def periods(rows: list[dict], phase: int, command: int) -> list[list[dict]]:
    """The uninterrupted stretches of ``command`` in ``phase`` (its gait periods), in order."""
    out: list[list[dict]] = []
    prev = None
    for i, r in enumerate(rows):
        if int(r["phase"]) == phase and int(r["command"]) == command:
            if prev != i - 1:
                out.append([])
            out[-1].append(r)
            prev = i
    return out


def last_period(rows: list[dict], phase: int, command: int) -> list[dict]:
    """The trace rows of the last uninterrupted stretch of ``command`` in ``phase``."""
    stretches = periods(rows, phase, command)
    return stretches[-1] if stretches else []


def period_cycles(rows: list[dict], steps: list[dict], phase: int, command: int) -> list[dict]:
    """Per gait period of ``command`` in ``phase``, in order: ``cycle`` (a letter per
    distinct set of (state, action) pairs of the period's last cycle, :func:`find_cycle`,
    the first seen is "A"; None if it has no cycle with steps), ``length`` (ticks),
    ``steps`` performed in the period and their mean ``cost``. A gait whose letters
    change from period to period, or whose cost does with the same letter, shows why
    its rolling means leave the convergence band."""
    ids: dict[frozenset, str] = {}
    out = []
    mode = MODES[command]
    for per in periods(rows, phase, command):
        t0, t1 = int(per[0]["tick"]), int(per[-1]["tick"])
        c = find_cycle(per)
        cid = None
        if c is not None:
            key = frozenset((r["state"], r["action"]) for r in per[c[1]: c[1] + c[0]])
            cid = ids.setdefault(key, chr(ord("A") + len(ids)) if len(ids) < 26 else "?")
        costs = [s["cost"] for s in steps if s["command"] == mode and t0 <= s["tick"] <= t1]
        out.append({"cycle": cid, "length": None if c is None else c[0], "steps": len(costs),
                    "cost": round(sum(costs) / len(costs), 1) if costs else None})
    return out


def cycle_settled(rows: list[dict], phase: int, command: int, start: int) -> dict:
    """When the gait's cycle stopped changing: the periods of ``command`` in
    ``phase``, from the last back, that walk the same cycle as the last one
    (the same set of (state, action) pairs in the latest three repeats with
    steps, :func:`find_cycle`); ``settled_at_tick`` is the first tick of the
    earliest of them, from the phase's start (None when the last period has no
    such cycle); ``cycle_length`` counts the cycle's distinct (state, action)
    pairs. Unlike the cost criterion, this is blind to how the drive's step
    boundaries fall within a cycle."""
    sets = []
    for per in periods(rows, phase, command):
        c = find_cycle(per)
        sets.append(None if c is None else
                    (frozenset((r["state"], r["action"]) for r in per[c[1]: c[1] + c[0]]), int(per[0]["tick"])))
    if not sets or sets[-1] is None:
        return {"settled_at_tick": None, "periods": 0, "cycle_length": None}
    last, k = sets[-1][0], len(sets) - 1
    while k > 0 and sets[k - 1] is not None and sets[k - 1][0] == last:
        k -= 1
    return {"settled_at_tick": sets[k][1] - start, "periods": len(sets) - k, "cycle_length": len(last)}


def write_steps(out: Path, steps: list[dict]) -> None:
    cols = ["tick", "phase", "command", "cost", "ticks"]
    for name, rows in (("steps.csv", steps), ("transitions.csv", [s for s in steps if s["transition"]])):
        with open(out / name, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            for s in rows:
                w.writerow([s[c] for c in cols])


SIGN = {"forward": (0, 1.0), "backward": (0, -1.0), "left": (1, 1.0), "right": (1, -1.0)}  # (dx|dyaw, sign)


def late_progress(drive_rows: list[dict], start: int, ticks: int, late: float = 0.2) -> dict:
    """Per gait, the body's net motion along the gait (cm forward / backward,
    degrees left / right) per 100 ticks in force, over the last ``late`` of the
    phase: what the gaits really do, whatever the drive counted as steps. (The
    motion in row t is the transition into t, made under row t-1's command.)"""
    lo, hi = start + int(ticks * (1 - late)), start + ticks
    acc = {m: [0.0, 0] for m in MODES}
    by_tick = {int(r["tick"]): r for r in drive_rows}
    for t in range(max(lo, 1), hi):
        prev, row = by_tick.get(t - 1), by_tick.get(t)
        if prev is None or row is None or row["dx"] == "":
            continue
        m = MODES[int(prev["command"])]
        k, sign = SIGN[m]
        acc[m][0] += sign * (100.0 * float(row["dx"]) if k == 0 else math.degrees(float(row["dyaw"])))
        acc[m][1] += 1
    return {m: round(100.0 * v / n, 2) if n else None for m, (v, n) in acc.items()}


def summarize(dep: Deployment, steps: list[dict], wall_s: float | None,
              drive_rows: list[dict] | None = None, rows: list[dict] | None = None) -> dict:
    """``rows``: the locomotion trace (for when each gait's cycle settled)."""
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
            F = final_cost(costs)
            gaits[m] = {"steps": len(mine), "converged_at_tick": converged_at(ticks, costs),
                        "final_cost_per_step": None if F is None else round(F, 3)}
        trans = [s["cost"] for s in steps if s["phase"] == i and s["transition"]]
        q = max(1, len(trans) // 4)
        if drive_rows:
            for m, v in late_progress(drive_rows, starts[i], p.ticks).items():
                gaits[m]["late_progress_per_100_ticks"] = v
        if rows:
            for c, m in enumerate(MODES):
                cs = cycle_settled(rows, i, c, starts[i])
                gaits[m].update({"cycle_settled_at_tick": cs["settled_at_tick"], "cycle_periods": cs["periods"],
                                 "cycle_length": cs["cycle_length"]})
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
            level: str = "locomotion", rows: list[dict] | None = None, dest: Path | None = None) -> dict:
    """steps.csv, transitions.csv and summary.json of one robot (default the first)
    from the run in ``out``, written into ``dest`` (default ``out``). ``rows``: the
    level's trace, if the caller has read it already."""
    robot = robot or dep.robots[0].name
    if rows is None:
        rows = read_trace(out / "trace" / f"{robot}.{level}.csv")
    dest = Path(dest or out)
    steps = steps_from_trace(rows)
    write_steps(dest, steps)
    r = next(x for x in dep.robots if x.name == robot)
    # the judge of the level (the gait drive): its trace has the body's motion under each command
    path = out / "trace" / f"{robot}.{r.judge.name}.csv" if r.judge else None
    drive_rows = read_trace(path) if path and path.exists() else None
    if drive_rows and not {"command", "dx", "dyaw"} <= set(drive_rows[0]):
        drive_rows = None  # a judge that does not trace the motion
    summary = summarize(dep, steps, wall_s, drive_rows, rows)
    if len(dep.robots) > 1:
        summary["robot"] = robot
    (dest / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary

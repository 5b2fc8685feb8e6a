"""Fault survey: what each actuator fault leaves of the scripted trots (issue 16 item 6).

``python -m deploy.bench.fault_survey [--json] [--triples] [--world FILE] [--settle 3] [--cycles 9]``

For the intact robot and every fault set of one or two disabled actuators (8 single
ones, 28 pairs; with ``--triples`` also the 56 sets of three), run each scripted trot of :mod:`world.scripted_gaits` from the start
pose (a full :meth:`~world.sim.Simulation.reset`, then the faults set) for ``--settle``
cycles of 4 ticks, then measure ``--cycles`` cycles: per cycle the forward and lateral
(left > 0) distance in cm and the yaw in degrees (counter-clockwise > 0), summed over
the ticks in each tick's own heading frame (the ``motion`` reading), and the share of
ticks with the belly on the ground. A straight trot's yaw is its *veer*, a turn trot's
distance its *drift*. About 18 s for the 37 default sets. The default world is world/flat_anchor_no_traction.toml
(a disabled horizontal actuator's foot has no traction).

A mode counts as *kept* when it moves the right way with at least :data:`KEEP` of the
intact robot's rate (the turns: their yaw; forward / backward: their distance), and as
*lost* when it makes less than :data:`LOST` of it the right way (or goes the wrong way).
The survey ends with the fault sets that lose exactly one turn and keep the other three
modes, best first (the most of the kept modes' smallest ratio, then the least of the lost
turn's), with their forward veer: the candidates for the "severe malfunction"
(docs/severe-fault.md).

The scripted trots are hand-written for the intact body; a learner may find other gaits
for a faulty one, so a mode lost here is lost to these trots, not necessarily to the robot.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys

from world.robot import LEG_NAMES, N_LEGS
from world.scripted_gaits import GAITS
from world.sim import Simulation
from world.worldfile import bundled_world, load_world_file

MODES = ("forward", "backward", "left", "right")
KEEP = 0.35    # a kept mode: >= this share of the intact rate, the right way
LOST = 0.15    # a lost mode: < this share of the intact rate the right way (or the wrong way)
_SHORT = {"front_right": "FR", "front_left": "FL", "rear_left": "RL", "rear_right": "RR"}
ACTUATORS = [(leg, d) for leg in range(N_LEGS) for d in ("v", "h")]


def label(faults) -> str:
    """E.g. ``"FR.h+FL.h"``; ``"intact"`` for none (leg0 FR, leg1 FL, leg2 RL, leg3 RR)."""
    if not faults:
        return "intact"
    return "+".join(f"{_SHORT[LEG_NAMES[leg]]}.{d}" for leg, d in faults)


def fault_sets(triples: bool = False) -> list[tuple]:
    """Intact, the 8 single actuators, the 28 pairs (and the 56 triples)."""
    out = [()] + [(a,) for a in ACTUATORS] + list(itertools.combinations(ACTUATORS, 2))
    return out + list(itertools.combinations(ACTUATORS, 3)) if triples else out


def run_mode(sim: Simulation, faults, mode: str, settle: int, cycles: int) -> dict:
    """One trot from the start pose with ``faults``; per-cycle figures (module docstring)."""
    for leg, d in ACTUATORS:
        sim.set_fault("r0", leg, d, False)
    sim.reset()
    for leg, d in faults:
        sim.set_fault("r0", leg, d, True)
    gait = GAITS[mode]
    fwd = lat = yaw = 0.0
    belly = 0
    fallen = False
    for t in range(4 * (settle + cycles)):
        r = sim.step({"r0": gait[t % 4]})["r0"]
        if t >= 4 * settle:
            m = r["motion"]
            fwd, lat, yaw = fwd + m[0], lat + m[1], yaw + m[2]
            belly += bool(r["belly_contact"])
        fallen = fallen or r["fallen"]
    n = 4 * cycles
    return {"forward_cm": 100.0 * fwd / cycles, "lateral_cm": 100.0 * lat / cycles,
            "yaw_deg": math.degrees(yaw) / cycles, "belly": belly / n, "fallen": fallen}


def rate(mode: str, m: dict) -> float:
    """The mode's own rate, signed so that > 0 is the intended way: cm or degrees per cycle."""
    return {"forward": m["forward_cm"], "backward": -m["forward_cm"],
            "left": m["yaw_deg"], "right": -m["yaw_deg"]}[mode]


def survey(world: str | None = None, settle: int = 3, cycles: int = 9, sets=None,
           progress=None) -> dict:
    """``{"world", "settle", "cycles", "rows": [{"faults", "label", "modes": {mode: {...}}}]}``;
    each mode also gets ``ratio``: its rate over the intact robot's."""
    spec = load_world_file(world or bundled_world("flat_anchor_no_traction"))
    sets = fault_sets() if sets is None else list(sets)
    if () not in [tuple(x) for x in sets]:
        sets = [()] + sets   # the reference
    rows = []
    with Simulation(spec) as sim:
        for faults in sets:
            modes = {m: run_mode(sim, faults, m, settle, cycles) for m in MODES}
            rows.append({"faults": [list(f) for f in faults], "label": label(faults), "modes": modes})
            if progress:
                progress(rows[-1])
    intact = next(r for r in rows if not r["faults"])
    for row in rows:
        for m in MODES:
            ref = rate(m, intact["modes"][m])
            row["modes"][m]["ratio"] = rate(m, row["modes"][m]) / ref if ref > 0 else float("nan")
    return {"world": spec.source, "settle": settle, "cycles": cycles, "rows": rows,
            "intact": {m: rate(m, intact["modes"][m]) for m in MODES},
            "one_turn_lost": one_turn_lost(rows)}


def one_turn_lost(rows) -> list[dict]:
    """Fault sets that lose exactly one turn and keep the other three modes, best first."""
    out = []
    for row in rows:
        ratio = {m: row["modes"][m]["ratio"] for m in MODES}
        for lost, kept_turn in (("left", "right"), ("right", "left")):
            kept = [ratio["forward"], ratio["backward"], ratio[kept_turn]]
            if ratio[lost] < LOST and min(kept) >= KEEP and not any(row["modes"][m]["fallen"] for m in MODES):
                out.append({"label": row["label"], "faults": row["faults"], "lost": lost,
                            "lost_ratio": ratio[lost], "kept_min_ratio": min(kept),
                            "forward_veer_deg": row["modes"]["forward"]["yaw_deg"]})
    out.sort(key=lambda c: (-c["kept_min_ratio"], c["lost_ratio"]))
    return out


def table(result: dict) -> str:
    """A Markdown table: per fault set, each mode's rate per cycle (its ratio to intact),
    the straight trots' veer (deg), the turns' drift (cm) and the most belly of a mode."""
    lines = ["| faults | forward cm | veer deg | backward cm | veer deg | left deg | drift cm | "
             "right deg | drift cm | belly % |", "|" + "---|" * 10]
    for row in result["rows"]:
        md = row["modes"]
        cells = [row["label"]]
        for m in MODES:
            x = md[m]
            if m in ("forward", "backward"):
                cells += [f"{x['forward_cm']:+.1f} ({x['ratio']:.2f})", f"{x['yaw_deg']:+.1f}"]
            else:
                cells += [f"{x['yaw_deg']:+.1f} ({x['ratio']:.2f})",
                          f"{math.hypot(x['forward_cm'], x['lateral_cm']):.1f}"]
        belly = f"{100 * max(md[m]['belly'] for m in MODES):.0f}"
        cells.append(belly + (" fell" if any(md[m]["fallen"] for m in MODES) else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deploy.bench.fault_survey", description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--triples", action="store_true", help="also every set of three actuators")
    ap.add_argument("--world", help="world file (default world/flat_anchor_no_traction.toml)")
    ap.add_argument("--settle", type=int, default=3, help="cycles before measuring (default 3)")
    ap.add_argument("--cycles", type=int, default=9, help="cycles measured (default 9)")
    args = ap.parse_args(argv)
    if args.settle < 0 or args.cycles < 1:
        ap.error("--settle must be >= 0 and --cycles >= 1")
    prog = None if args.json else (lambda row: print(f"  {row['label']}", file=sys.stderr, flush=True))
    result = survey(args.world, args.settle, args.cycles, sets=fault_sets(args.triples), progress=prog)
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        print()
        return 0
    print(f"world {result['world']}: {result['settle']} cycles to settle, {result['cycles']} measured; "
          "per cycle, (ratio to intact)")
    print(table(result))
    print()
    print(f"one turn lost (< {LOST} of intact) while forward, backward and the other turn keep >= {KEEP}:")
    for c in result["one_turn_lost"] or [{"label": "none", "lost": "-", "lost_ratio": float("nan"),
                                          "kept_min_ratio": float("nan")}]:
        print(f"  {c['label']}: {c['lost']} turn at {c['lost_ratio']:.2f}, the others at >= "
              f"{c['kept_min_ratio']:.2f}, forward veer {c.get('forward_veer_deg', float('nan')):+.1f} deg/cycle")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``dacs bench forage``: the navigation ABM against a random and a hand-written navigator.

Per seed: the locomotion ABM first learns its gaits under the gait drive
(``deploy/paper.toml``'s intact phase, ``--pretrain`` ticks; 0: every level
learns from scratch), then
``deploy/forage.toml`` runs three times from that locomotion (``--init``),
once per navigator over the same locomotion, world and seed:
``navigation`` (the ABM), ``navigation_steer`` (turn toward the smell, then
walk) and ``navigation_random``. Each run has the forage file's phases:
intact, then severe (an actuator failure that makes a gait impossible).

``--restore`` ticks (default 10,000) then follow with the severe phase's
actuators restored (``restored`` in the JSON: the food rates and the learned
navigator's recovery to 0.8 of its intact rate).

Figures per run and phase, from the hunger drive's and the navigator's traces:
food eaten, falls and wall-contact ticks per 1,000 ticks over the last
``late`` fraction of the phase (the learned navigator is still learning
before); ``ticks_to_90``: the first tick (from the phase's start) at which
the learned navigator's food rate over the last ``window`` ticks reaches 90%
of the hand-written one's late rate; after the severe fault,
``recovery_ticks``: the first tick of the severe phase at which that rolling
rate is back at 0.8 of the learned navigator's intact late rate. The JSON's
top-level figures are medians over seeds; ``runs`` has each seed's.
"""
from __future__ import annotations

import csv
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from ..deployment import load_deployment
from .learn import median_ticks

HERE = Path(__file__).resolve().parents[1]
NAVIGATORS = ("navigation", "navigation_steer", "navigation_random")
SHORT = {"navigation": "learned", "navigation_steer": "scripted", "navigation_random": "random"}


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def rolling_first(events: list[int], start: int, end: int, window: int, rate: float) -> int | None:
    """The first tick t in [start + window, end) at which the events (ticks) in
    (t - window, t] reach ``rate`` per 1,000 ticks, as ticks from ``start``."""
    need = rate * window / 1000.0
    ev = sorted(e for e in events if start <= e < end)
    j = 0
    for i, e in enumerate(ev):
        while ev[j] <= e - window:
            j += 1
        if e >= start + window and i - j + 1 >= need > 0:
            return e - start
    return None


def run_figures(out: Path, dep, late: float) -> dict:
    """Per phase: food, falls and wall-contact ticks per 1,000 late ticks, and the
    ticks at which food was eaten (for the rolling rates)."""
    hunger = _rows(out / "trace" / "r0.hunger.csv")
    nav = _rows(out / "trace" / "r0.navigation.csv")
    wall = {int(r["tick"]) for r in nav if r.get("wall") == "1"}
    eaten = [int(r["tick"]) for r in hunger if r["performed"] == "1"]
    falls, prev = [], 0
    for r in hunger:
        n = int(r["falls_total"])
        if n > prev:
            falls.append(int(r["tick"]))
        prev = n
    phases, start = {}, 0
    for p in dep.phases:
        lo = start + int(p.ticks * (1 - late))
        n = start + p.ticks - lo
        per = lambda ev: round(1000.0 * sum(lo <= t < start + p.ticks for t in ev) / n, 3)  # noqa: E731
        phases[p.name] = {"start": start, "ticks": p.ticks, "food_per_1000": per(eaten),
                          "falls_per_1000": per(falls), "wall_ticks_per_1000": per(wall),
                          "food_total": sum(start <= t < start + p.ticks for t in eaten)}
        start += p.ticks
    return {"phases": phases, "eaten_ticks": eaten}


def _forage(args) -> dict:
    seed, nav, ticks, pre_dir, late, out_root, restore = args
    from ..deployment import PhaseDecl
    from ..inproc import run_inproc

    dep = load_deployment(HERE / "forage.toml")
    if restore:  # a last phase with the severe phase's actuators restored
        severe = dep.phases[1]
        dep.phases.append(PhaseDecl("restored", restore, [{**f, "disabled": False} for f in severe.faults]))
    lv = dep.robots[0].levels[1]
    if nav != lv.plugin:
        lv.plugin, lv.params = nav, {k: v for k, v in lv.params.items() if k in ("faulty", "step", "R_g")}
    dep = dep.with_overrides(seed=seed, ticks=ticks, init_from=pre_dir)
    out = Path(out_root) / f"seed{seed}-{SHORT[nav]}"
    run_inproc(dep, out)
    return {"seed": seed, "navigator": SHORT[nav], **run_figures(out, dep, late)}


def _pretrain(args) -> str:
    seed, ticks, out_root = args
    from ..inproc import run_inproc

    dep = load_deployment(HERE / "paper.toml")
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=seed, ticks=ticks)
    out = Path(out_root) / f"seed{seed}-gaits"
    run_inproc(dep, out)
    return str(out)


def _med(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return None if not xs else statistics.median(xs)


def bench_forage(seeds: int = 3, first_seed: int = 1, ticks: int | None = None, pretrain: int = 8000,
                 late: float = 0.25, window: int = 4000, workers: int = 2, keep: str | None = None,
                 restore: int = 10000) -> dict:
    seeds_ = list(range(first_seed, first_seed + seeds))
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or tmp
        ctx = get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            if pretrain:
                pre = dict(zip(seeds_, pool.map(_pretrain, [(s, pretrain, root) for s in seeds_])))
                print(f"bench forage: locomotion pretrained for seeds {seeds_}", file=sys.stderr)
            else:  # every level learns from scratch
                pre = {s: None for s in seeds_}
            jobs = [(s, nav, ticks, pre[s], late, root, restore) for s in seeds_ for nav in NAVIGATORS]
            results = []
            for r in pool.map(_forage, jobs):
                results.append(r)
                print(f"bench forage: seed {r['seed']} {r['navigator']}: "
                      + ", ".join(f"{k} {v['food_per_1000']} food/1000" for k, v in r["phases"].items()),
                      file=sys.stderr)
    runs = []
    for s in seeds_:
        by = {r["navigator"]: r for r in results if r["seed"] == s}
        names = list(by["learned"]["phases"])
        intact, severe = names[:2]
        li, ls = by["learned"]["phases"][intact], by["learned"]["phases"][severe]
        si = by["scripted"]["phases"][intact]
        ev = by["learned"]["eaten_ticks"]
        runs.append({
            "seed": s,
            **{f"{n}_{ph}": {k: v for k, v in by[n]["phases"][ph].items() if k not in ("start", "ticks")}
               for n in ("learned", "scripted", "random") for ph in names},
            "ticks_to_90": rolling_first(ev, li["start"], li["start"] + li["ticks"], window,
                                         0.9 * si["food_per_1000"]),
            "recovery_ticks": rolling_first(ev, ls["start"], ls["start"] + ls["ticks"], window,
                                            0.8 * li["food_per_1000"]),
        })
        if len(names) > 2:
            lr = by["learned"]["phases"][names[2]]
            runs[-1]["restored_recovery_ticks"] = rolling_first(ev, lr["start"], lr["start"] + lr["ticks"],
                                                                window, 0.8 * li["food_per_1000"])
    med = lambda key, ph, f: _med([r[f"{key}_{ph}"][f] for r in runs])  # noqa: E731
    intact, severe = list(results[0]["phases"])[:2]
    return {
        "benchmark": "forage", "seeds": seeds_, "pretrain_ticks": pretrain, "late_fraction": late, "window": window,
        "learned_food_per_1000": med("learned", intact, "food_per_1000"),
        "random_food_per_1000": med("random", intact, "food_per_1000"),
        "scripted_food_per_1000": med("scripted", intact, "food_per_1000"),
        "learned_falls_per_1000": med("learned", intact, "falls_per_1000"),
        "learned_wall_ticks_per_1000": med("learned", intact, "wall_ticks_per_1000"),
        "ticks_to_90": median_ticks([r["ticks_to_90"] for r in runs]),
        "severe": {"learned_food_per_1000": med("learned", severe, "food_per_1000"),
                   "scripted_food_per_1000": med("scripted", severe, "food_per_1000"),
                   "random_food_per_1000": med("random", severe, "food_per_1000"),
                   "recovery_ticks": median_ticks([r["recovery_ticks"] for r in runs])},
        **({"restored": {"learned_food_per_1000": med("learned", "restored", "food_per_1000"),
                         "scripted_food_per_1000": med("scripted", "restored", "food_per_1000"),
                         "random_food_per_1000": med("random", "restored", "food_per_1000"),
                         "recovery_ticks": median_ticks([r.get("restored_recovery_ticks") for r in runs])}}
           if restore else {}),
        "runs": runs,
    }


def register(sub) -> None:
    from . import add_bench

    sp = add_bench(sub, "forage", "the navigation ABM against a random and a hand-written navigator",
                   lambda a: bench_forage(seeds=a.seeds, first_seed=a.first_seed, ticks=a.ticks,
                                          pretrain=a.pretrain, restore=a.restore))
    sp.add_argument("--seeds", type=int, default=3, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run")
    sp.add_argument("--pretrain", type=int, default=8000,
                    help="ticks of gait training (paper.toml's intact phase) before foraging")
    sp.add_argument("--restore", type=int, default=10000,
                    help="ticks of a last phase with the severe phase's actuators restored (0: none)")

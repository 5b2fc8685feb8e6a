"""``dacs bench collective_food``: the collective foraging level against the same robots alone.

Per seed: both robots' locomotion ABMs first learn their gaits under the gait drive
(``deploy/collective.toml``'s intact phase, ``--pretrain`` ticks), and start from them
(``--init``); then ``deploy/collective_forage.toml`` runs twice in one
process, same world, seed and robots: *with* its ``[[collective]]`` level, and *without*
it (each robot's hunger drive then seeks the nearest food, as a robot alone). Both have
the file's phases: intact, then crippled (r0 loses two actuators).

Figures, from the hunger drives' and the collective's traces: meals per 1,000 ticks of
the collective (both robots) per phase and over the run; ``collective_food_rate_ratio``
is with / without over all seeds' meals of the whole run. The take-over: the patches r0
held at the end of the intact phase, the ticks from the fault until another robot held
them (``handover_ticks``: the level's ``patience_ticks`` while r0 still eats there), and in
the crippled phase r1's meals at their items (``takeover_meals``) and the ticks from the
fault to the first of them (``takeover_first_meal_ticks``), with and without the level.
"""
from __future__ import annotations

import csv
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from deploy.run.deployment import load_deployment

HERE = Path(__file__).resolve().parents[1]
FILE = HERE / "collective_forage.toml"
CRIPPLED = "r0"  # the robot the file's second phase cripples


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _ate(row: dict) -> list[int]:
    return [int(x) for x in row.get("ate", "").split()]


def run_figures(out: Path, dep, patches: list[list[int]]) -> dict:
    """Meals per phase (all robots, and per robot), and r1's meals at r0's patches in the
    phases after the first."""
    robots = [r.name for r in dep.robots]
    meals = {r: [(int(x["tick"]), _ate(x)) for x in _rows(out / "trace" / f"{r}.hunger.csv")
                 if x["performed"] == "1"] for r in robots}
    bounds, start = [], 0
    for p in dep.phases:
        bounds.append((p.name, start, start + p.ticks))
        start += p.ticks
    held, handed = None, None
    team = out / "trace" / "_collective.forage.csv"
    if team.exists():  # r0's patches at the end of the intact phase, and when they went to another
        rows = _rows(team)
        last = next(r for r in reversed(rows) if int(r["tick"]) < bounds[0][2])
        holders = [int(h) for h in last["holders"].split()]
        held = [p for p, h in enumerate(holders) if h == robots.index(CRIPPLED)]
        handed = next((int(r["tick"]) - bounds[1][1] for r in rows if int(r["tick"]) >= bounds[1][1]
                       and any(int(r["holders"].split()[p]) != robots.index(CRIPPLED) for p in held)), None)
    phases = {}
    for name, lo, hi in bounds:
        n = {r: sum(1 for t, _ in meals[r] if lo <= t < hi) for r in robots}
        phases[name] = {"ticks": hi - lo, "meals": sum(n.values()), "meals_by_robot": n,
                        "food_per_1000": round(1000.0 * sum(n.values()) / (hi - lo), 3)}
    return {"phases": phases, "meals": sum(len(m) for m in meals.values()), "ticks": start,
            "r0_patches": held, "handover_ticks": handed, "meals_at": {r: [(t, items) for t, items in m] for r, m in meals.items()},
            "bounds": bounds}


def takeover(fig: dict, items: list[int], taker: str = "r1") -> dict:
    """The taker's meals at ``items`` in the crippled phase, and the ticks to the first."""
    _, lo, hi = fig["bounds"][1]
    ticks = [t for t, ate in fig["meals_at"][taker] if lo <= t < hi and set(ate) & set(items)]
    return {"takeover_meals": len(ticks), "takeover_first_meal_ticks": (ticks[0] - lo) if ticks else None}


def _fresh(out: Path) -> Path:
    """A run's folder, which must not hold an earlier run (its checkpoints would resume it)."""
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--keep: {out} holds an earlier run; expected a new or empty folder")
    return out


def _pretrain(args) -> str:
    """Both robots learn their gaits side by side under the gait drive (``deploy/collective.toml``'s
    intact phase, r0 and r1 with the seeds they have in the forage runs)."""
    seed, ticks, out_root = args
    from deploy.run.inproc import run_inproc

    dep = load_deployment(HERE / "collective.toml")
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=seed, ticks=ticks)
    names = [r.name for r in load_deployment(FILE).robots]
    if [r.name for r in dep.robots] != names:
        raise ValueError(f"{HERE / 'collective.toml'}: robots {[r.name for r in dep.robots]}, expected {names}")
    out = _fresh(Path(out_root) / f"seed{seed}-gaits")
    run_inproc(dep, out)
    return str(out)


def _forage(args) -> dict:
    seed, with_level, ticks, init, out_root = args
    from deploy.run.inproc import run_inproc

    dep = load_deployment(FILE)
    patches = [list(p) for p in dep.collectives[0].params["patches"]]
    if not with_level:
        dep.collectives = []
    dep = dep.with_overrides(seed=seed, ticks=ticks, init_from=init)
    out = _fresh(Path(out_root) / f"seed{seed}-{'with' if with_level else 'without'}")
    run_inproc(dep, out)
    return {"seed": seed, "with": with_level, "patches": patches, **run_figures(out, dep, patches)}


def food_rate_ratio(seeds: int, first_seed: int = 1, ticks: int | None = None, pretrain: int = 8000,
                    workers: int = 2, keep: str | None = None) -> dict:
    """With-level food rate / without over the seeds (``collective_food_rate_ratio``), and
    the per-phase and take-over figures (module docstring)."""
    seeds_ = list(range(first_seed, first_seed + seeds))
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or tmp
        ctx = get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            init = dict(zip(seeds_, pool.map(_pretrain, [(s, pretrain, root) for s in seeds_]))) if pretrain \
                else {s: None for s in seeds_}
            jobs = [(s, w, ticks, init[s], root) for s in seeds_ for w in (True, False)]
            results = []
            for r in pool.map(_forage, jobs):
                results.append(r)
                print(f"bench collective_food: seed {r['seed']} {'with' if r['with'] else 'without'} the level: "
                      + ", ".join(f"{k} {v['meals']} meals" for k, v in r["phases"].items()), file=sys.stderr)
    runs = []
    for s in seeds_:
        w = next(r for r in results if r["seed"] == s and r["with"])
        wo = next(r for r in results if r["seed"] == s and not r["with"])
        items = [i for p in (w["r0_patches"] or []) for i in w["patches"][p]]
        runs.append({"seed": s, "ticks": w["ticks"], "r0_patches": w["r0_patches"], "r0_items": items,
                     "handover_ticks": w["handover_ticks"],
                     "with": {"meals": w["meals"], "phases": w["phases"], **takeover(w, items)},
                     "without": {"meals": wo["meals"], "phases": wo["phases"], **takeover(wo, items)}})
    names = list(runs[0]["with"]["phases"])
    tot = lambda key, ph=None: sum(r[key]["meals"] if ph is None else r[key]["phases"][ph]["meals"]  # noqa: E731
                                   for r in runs)
    ratio = lambda a, b: round(a / b, 3) if b else None  # noqa: E731
    med = lambda xs: None if not [x for x in xs if x is not None] else statistics.median(  # noqa: E731
        [x for x in xs if x is not None])
    ticks_all = sum(r["ticks"] for r in runs)
    return {
        "benchmark": "collective_food", "seeds": seeds_, "pretrain_ticks": pretrain, "robots": 2,
        "navigator": "navigation_steer_items (hand-written)", "locomotion": "the locomotion ABM, pretrained gaits",
        "collective_food_rate_ratio": ratio(tot("with"), tot("without")),
        "with_food_per_1000": round(1000.0 * tot("with") / ticks_all, 3),
        "without_food_per_1000": round(1000.0 * tot("without") / ticks_all, 3),
        "phase_ratio": {ph: ratio(tot("with", ph), tot("without", ph)) for ph in names},
        "handover_ticks": med([r["handover_ticks"] for r in runs]),
        "takeover_meals": {"with": sum(r["with"]["takeover_meals"] for r in runs),
                           "without": sum(r["without"]["takeover_meals"] for r in runs)},
        "takeover_first_meal_ticks": {"with": med([r["with"]["takeover_first_meal_ticks"] for r in runs]),
                                      "without": med([r["without"]["takeover_first_meal_ticks"] for r in runs])},
        "runs": runs,
    }


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "collective_food", "collective foraging: the collective level against the same robots alone",
                   lambda a: food_rate_ratio(a.seeds, a.first_seed, ticks=a.ticks, pretrain=a.pretrain,
                                             workers=a.workers, keep=a.keep))
    sp.add_argument("--seeds", type=int, default=3, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run (the file's phases scaled)")
    sp.add_argument("--pretrain", type=int, default=8000,
                    help="ticks of gait training (collective.toml's intact phase) before foraging (0: from scratch)")
    sp.add_argument("--workers", type=int, default=2, help="runs at once")
    sp.add_argument("--keep", metavar="DIR", default=None, help="keep every run's results in DIR")

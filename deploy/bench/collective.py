"""``dacs bench collective``: what sharing buys a collective of robots, and what N robots cost.

Every run is ``deploy/paper.toml``'s intact phase (``--ticks``, default its 8,000) in one
process, over seeds, 2 runs at a time. A robot's figure is the tick (from its phase's start)
from which it has learned its four gaits: its cost per step over them (each gait's 20-step
rolling mean, averaged) stays within 10% of the *level* of its seed, what a robot learning
alone typically ends at (:func:`learned_ticks`); None if it never gets there for good. A figure over robots and seeds is their median, a None ranking
after every tick (``bench learn``'s ``median_ticks``). ``strict`` holds the same figures by
the main job's convergence criterion (``deploy.reports.analysis``: within 10% of the robot's *own*
final cost), which compares a run only with its own end: a gait whose cost still falls late
in the phase "converges" late however fast it learned (docs/collective.md).

* ``alone_ticks_to_converge`` (K = "2", "4"): robots r0..rK-1 each alone in its world,
  learning from scratch, with the seeds they have in a collective (a level's seed comes
  from the run seed and its robot's name);
* ``shared_ticks_to_converge`` (K = "2", "4"): K robots in one world sharing their
  locomotion ABM every ``every`` ticks (``[sharing]``, ``deploy/collective_shared.toml``);
  ``sharing_speedup_4`` = alone / shared with 4 (target >= 2);
* ``shared_rotated_ticks_to_converge`` (K = "4"): the same, but robot i's gait drive starts
  its cycle at gait i (``order`` rotated), so that at every tick each gait is walked by
  one robot; ``sharing_speedup_4_rotated`` = alone / that. Why: the drive gives each gait
  200 ticks in turn, and a gait's evaluations are learned mostly while it is commanded;
  with one schedule for all, sharing multiplies the samples per gait period but not the
  periods (docs/collective.md);
* ``newcomer_ticks_to_converge``: r3 joins (``join_phase = 1``) after r0..r2 have learned
  and shared for ``--before`` ticks, having merged every exchange while it held still;
  its figure counts from its join. ``scratch_ticks_to_converge``: the alone robots' (K = 4);
  ``newcomer_vs_scratch`` = newcomer / scratch (target <= 0.25);
* ``collective_food_rate_ratio``: ``deploy/bench/collective_food.py``'s
  ``food_rate_ratio`` over the same seeds (the collective level above the drives;
  ``--skip-food``: null);
* ``scale``: 1, 2, 4 and 8 robots sharing in one world, ``--scale-ticks`` ticks each:
  microseconds per robot-tick over the bus (``dacs up``: the world service's lockstep
  clock, start-up excluded, and the physics' part of it) and in one process (``dacs run``),
  and of the world's physics alone (the scripted trot, ``bench world``'s measure);
  ``*_cost_ratio_8_vs_1`` = the cost per robot-tick at 8 / at 1;
* ``levels`` (per seed and gait), ``cost_per_step_by_round`` (per run kind, per round of
  the drive's schedule, 800 ticks: the median over the robots of the mean over the gaits of
  the mean cost per performed step), ``criterion``; ``--keep DIR`` writes every run's step
  costs to ``DIR/runs.json``; ``--runs FILE...`` gives the learning figures of such files,
  pooled, without new runs (no food or scale figures).
"""
from __future__ import annotations

import copy
import dataclasses
import json
import statistics
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from deploy.run.deployment import DeploymentError, PhaseDecl, SharingDecl, load_deployment
from deploy.bench.learn import PAPER, median_ticks

ROOT = Path(__file__).resolve().parents[2]
KS = (2, 4)
SCALE_NS = (1, 2, 4, 8)


def collective(k: int, seed: int, ticks: int | None, every: int | None, rotated: bool = False,
               join: int | None = None):
    """paper.toml's robot r0 as robots r0..rk-1 in one world, its intact phase; sharing every
    ``every`` ticks (None: none); ``rotated``: robot i's drive starts at gait i; ``join``:
    the last robot joins after that many ticks (a phase of its own before)."""
    from services.levels.gait_drive import MODES

    dep = load_deployment(PAPER).with_overrides(seed=seed)
    intact = dep.phases[0]
    base = dep.robots[0]
    robots = []
    for i in range(k):
        levels = [dataclasses.replace(lv, params=copy.deepcopy(lv.params)) for lv in base.levels]
        if rotated:
            drive = next(lv for lv in levels if lv.plugin == "gait")
            drive.params["order"] = list(MODES[i % 4:] + MODES[:i % 4])
        robots.append(dataclasses.replace(base, name=f"r{i}", levels=levels))
    dep.robots = robots
    dep.phases = [PhaseDecl(intact.name, ticks or intact.ticks, [])]
    if join is not None:
        dep.phases = [PhaseDecl("before", join, []), PhaseDecl("joined", ticks or intact.ticks, [])]
        robots[-1].join_phase = 1
    dep.sharing = SharingDecl(["locomotion"], every) if every else None
    dep.report = {}
    return dep


def alone(robot: str, seed: int, ticks: int | None):
    """paper.toml's robot as ``robot`` alone in its world (its level seeds as in a collective)."""
    dep = collective(1, seed, ticks, None)
    dep.robots[0].name = robot
    return dep


def _converged(dep, out: Path) -> tuple[dict, dict, dict, dict]:
    """Per robot, in its last phase (ticks from its start): the tick its four gaits had
    converged, per gait, its learning curve (per round of the drive's schedule,
    :func:`~deploy.bench.learn.schedule_window`, 800 ticks: each gait's period once, the
    mean over the gaits of the mean cost per performed step in it) and per gait its steps
    ``[ticks, costs]``."""
    import csv

    from deploy.reports.analysis import analyse
    from deploy.bench.learn import cost_curve, schedule_window

    conv, gaits, curves, series = {}, {}, {}, {}
    last = len(dep.phases) - 1
    start = sum(p.ticks for p in dep.phases[:last])
    for r in dep.robots:
        dest = out / r.name
        dest.mkdir(parents=True, exist_ok=True)
        ph = analyse(dep, out, robot=r.name, dest=dest)["phases"][dep.phases[-1].name]
        conv[r.name] = ph["converged_all_at_tick"]
        gaits[r.name] = {g: v["converged_at_tick"] for g, v in ph["gaits"].items()}
        with open(dest / "steps.csv", newline="") as f:
            steps = list(csv.DictReader(f))
        mine = [st for st in steps if int(st["phase"]) == last]
        series[r.name] = {g: [[int(st["tick"]) - start for st in mine if st["command"] == g],
                              [float(st["cost"]) for st in mine if st["command"] == g]] for g in gaits[r.name]}
        per_gait = cost_curve(steps, last, start, dep.phases[-1].ticks, schedule_window(dep))
        rounds = zip(*per_gait.values())
        curves[r.name] = [round(statistics.mean(x for x in w if x is not None), 3)
                          if any(x is not None for x in w) else None for w in rounds]
    return conv, gaits, curves, series


def _job(args) -> dict:
    kind, seed, ticks, every, extra = args
    from deploy.run.inproc import run_inproc

    if kind == "alone":
        dep = alone(extra, seed, ticks)
    elif kind == "newcomer":
        dep = collective(4, seed, ticks, every, join=extra)
    else:
        dep = collective(extra, seed, ticks, every, rotated=kind == "rotated")
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        run_inproc(dep, Path(tmp))
        conv, gaits, curves, series = _converged(dep, Path(tmp))
    return {"kind": kind, "seed": seed, "k": len(dep.robots), "extra": extra, "converged": conv,
            "gaits": gaits, "curves": curves, "series": series, "wall_s": round(time.monotonic() - t0, 1)}


def _median(xs: list) -> float | None:
    return median_ticks(xs) if xs else None


def _ratio(a, b) -> float | None:
    return round(a / b, 3) if a is not None and b else None


# ---- scale -------------------------------------------------------------------

def _scale(ticks: int, every: int) -> dict:
    from deploy.run.inproc import run_inproc
    from deploy.run.netutil import free_port
    from deploy.run.supervisor import Supervisor
    from deploy.bench.world import _physics

    out = {"ticks": ticks, "bus_us_per_robot_tick": {}, "bus_physics_us_per_robot_tick": {},
           "inproc_us_per_robot_tick": {}, "physics_us_per_robot_tick": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in SCALE_NS:
            dep = collective(n, 1, ticks, every if n > 1 else None)
            sup = Supervisor(dep, tmp / f"bus{n}", port=free_port(), progress=False)
            stats = tmp / f"bus{n}" / "world_stats.json"
            if sup.run() != 0 or not stats.exists():
                raise RuntimeError(f"bench collective: {n} robots over the bus failed (logs in {tmp / f'bus{n}'})")
            st = json.loads(stats.read_text())
            out["bus_us_per_robot_tick"][str(n)] = round(1e6 * st["lockstep_wall_s"] / (n * st["ticks"]), 1)
            out["bus_physics_us_per_robot_tick"][str(n)] = round(1e6 * st["physics_s"] / (n * st["ticks"]), 1)
            t = run_inproc(dep, tmp / f"inproc{n}")["wall_s"]
            out["inproc_us_per_robot_tick"][str(n)] = round(1e6 * t / (n * ticks), 1)
            out["physics_us_per_robot_tick"][str(n)] = round(1e6 / _physics(n, ticks), 1)
            print(f"bench collective: scale {n} robots: {out['bus_us_per_robot_tick'][str(n)]} us per robot-tick "
                  f"over the bus, {out['inproc_us_per_robot_tick'][str(n)]} in one process, "
                  f"{out['physics_us_per_robot_tick'][str(n)]} physics alone", file=sys.stderr, flush=True)
    for key in ("bus_us_per_robot_tick", "inproc_us_per_robot_tick", "physics_us_per_robot_tick"):
        v = out[key]
        out[key.replace("us_per_robot_tick", "cost_ratio_8_vs_1")] = _ratio(v["8"], v["1"])
    return out


# ---- the bench -----------------------------------------------------------------

def learned_ticks(runs: list[dict], tol: float = 0.1) -> dict:
    """Per run (in order) and robot, the tick (from its last phase's start) from which the
    robot's cost per step over its four gaits (:func:`services.abm.costs.mean_over_gaits`:
    each gait's 20-step rolling mean, averaged) stays within ``tol`` of the *level* of its
    seed (:func:`services.abm.costs.reached_at`); None if it never gets there for good. The
    level is the median over the seed's lone robots of their final cost per step over the
    four gaits (each gait's :func:`services.abm.costs.final_cost`, averaged): what a robot
    learning alone typically ends at. Over the four gaits and not gait by gait, because the
    lone robots' final costs of one gait differ by up to 2x (forward 6.7-12.5 per step in
    seed 1): a median per gait would leave most lone robots short of it in some gait by
    definition (docs/collective.md). Also the levels, by seed."""
    from services.abm.costs import final_cost, mean_over_gaits, reached_at

    def final(gaits):
        return statistics.mean(final_cost(c) for _, c in gaits.values())

    levels = {seed: statistics.median(final(g) for r in runs if r["kind"] == "alone" and r["seed"] == seed
                                      for g in r["series"].values())
              for seed in sorted({r["seed"] for r in runs})}
    per_run = [{name: reached_at(*mean_over_gaits(gaits), levels[r["seed"]], window=1, tol=tol)
                for name, gaits in r["series"].items()} for r in runs]
    return {"per_run": per_run, "levels": {str(k): round(v, 3) for k, v in levels.items()}}


KINDS = {("alone", None): "alone", ("shared", 2): "2 sharing", ("shared", 4): "4 sharing",
         ("rotated", 4): "4 sharing, rotated schedules", ("newcomer", None): "newcomer (from its join)"}


def plot_learning(runs: list[dict], levels: dict, path: Path, bin_ticks: int = 100) -> None:
    """Learning curves: per kind of run, the median over its robots and seeds (and the
    quartiles) of a robot's cost per step over the four gaits over its seed's level, per
    ``bin_ticks`` ticks; the bench's bar (1.1) dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from services.abm.costs import mean_over_gaits

    n = max(max(t for g in r["series"].values() for ts, _ in g.values() for t in ts) for r in runs) // bin_ticks + 1
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (kind, k), label in KINDS.items():
        rows = []
        for r in runs:
            if r["kind"] != kind or (k is not None and r["extra"] != k):
                continue
            for name, gaits in r["series"].items():
                if kind == "newcomer" and name != "r3":
                    continue
                row = np.full(n, np.nan)
                for t, m in zip(*mean_over_gaits(gaits)):
                    row[t // bin_ticks] = m / levels[str(r["seed"])]
                rows.append(row)
        if not rows:
            continue
        a = np.array(rows)
        keep = np.isfinite(a).any(axis=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            q1, med, q3 = np.nanpercentile(a[:, keep], [25, 50, 75], axis=0)
        x = (np.flatnonzero(keep) + 1) * bin_ticks
        line, = ax.plot(x, med, label=f"{label} ({len(rows)})")
        ax.fill_between(x, q1, q3, color=line.get_color(), alpha=0.12)
    ax.axhline(1.1, color="k", ls="--", lw=1, label="the bar: 1.1 x a lone robot's typical final cost")
    ax.set_yscale("log")
    ax.set_xlabel("tick (a newcomer's from its join)")
    ax.set_ylabel("cost per step over the 4 gaits / level")
    seeds = sorted({r["seed"] for r in runs})
    ax.set_title(f"dacs bench collective, seeds {seeds[0]}-{seeds[-1]}: median and quartiles over robots",
                 fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _tick_figures(runs: list[dict], ticks: list[dict]) -> dict:
    """The bench's figures from ``ticks`` (per run, in order: robot -> its tick or None)."""
    def of(kind, k=None, robots=None):
        return [v for r, t in zip(runs, ticks) if r["kind"] == kind and (k is None or r["extra"] == k
                                                                         or kind == "alone")
                for name, v in t.items() if robots is None or name in robots]

    alone = {str(k): of("alone", robots={f"r{i}" for i in range(k)}) for k in KS}
    shared = {str(k): of("shared", k) for k in KS}
    rotated = {"4": of("rotated", 4)}
    newcomer = of("newcomer", robots={"r3"})
    res = {
        "alone_ticks_to_converge": {k: _median(v) for k, v in alone.items()},
        "shared_ticks_to_converge": {k: _median(v) for k, v in shared.items()},
        "shared_rotated_ticks_to_converge": {k: _median(v) for k, v in rotated.items()},
        "newcomer_ticks_to_converge": _median(newcomer),
        "scratch_ticks_to_converge": _median(alone["4"]),
    }
    res["sharing_speedup_2"] = _ratio(res["alone_ticks_to_converge"]["2"], res["shared_ticks_to_converge"]["2"])
    res["sharing_speedup_4"] = _ratio(res["alone_ticks_to_converge"]["4"], res["shared_ticks_to_converge"]["4"])
    res["sharing_speedup_4_rotated"] = _ratio(res["alone_ticks_to_converge"]["4"],
                                              res["shared_rotated_ticks_to_converge"]["4"])
    res["newcomer_vs_scratch"] = _ratio(res["newcomer_ticks_to_converge"], res["scratch_ticks_to_converge"])
    res["per_robot"] = {"alone": alone, "shared": shared, "shared_rotated": rotated, "newcomer": newcomer,
                        "newcomer_peers": of("newcomer", robots={"r0", "r1", "r2"})}
    res["converged"] = {"alone": _count(alone["4"]), **{f"shared_{k}": _count(v) for k, v in shared.items()},
                        "shared_rotated_4": _count(rotated["4"]), "newcomer": _count(newcomer)}
    return res


def _count(xs: list) -> str:
    return f"{sum(x is not None for x in xs)}/{len(xs)}"


def _learning_runs(seed_list: list[int], ticks: int | None, every: int, before: int, workers: int) -> list[dict]:
    jobs = []
    for s in seed_list:  # seed by seed: each seed's figures are complete before the next starts
        jobs.append(("shared", s, ticks, every, 4))
        jobs += [("alone", s, ticks, None, f"r{i}") for i in range(max(KS))]
        jobs.append(("newcomer", s, ticks, every, before))
        jobs.append(("shared", s, ticks, every, 2))
        jobs.append(("rotated", s, ticks, every, 4))
    runs = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
        for r in ex.map(_job, jobs):
            runs.append(r)
            print(f"bench collective: {r['kind']} k={r['k']} seed {r['seed']}: all four converged at "
                  f"{r['converged']} ({r['wall_s']} s) [{len(runs)}/{len(jobs)}]", file=sys.stderr, flush=True)
    return runs


def load_runs(paths: list[str]) -> list[dict]:
    """The runs of earlier benches' ``--keep DIR/runs.json`` files, in order."""
    runs = []
    for p in paths:
        try:
            got = json.loads(Path(p).read_text())
        except (OSError, ValueError) as e:
            raise DeploymentError(f"--runs {p}: expected a runs.json that --keep wrote ({e})") from None
        if not isinstance(got, list) or not all(isinstance(r, dict) and {"kind", "seed", "series"} <= set(r)
                                                for r in got):
            raise DeploymentError(f"--runs {p}: expected a runs.json that --keep wrote (a list of runs)")
        runs += got
    if len({(r["seed"], r["kind"], str(r.get("extra"))) for r in runs}) != len(runs):
        raise DeploymentError("--runs: the files hold a run twice (a seed in two of them)")
    lone = {r["seed"] for r in runs if r["kind"] == "alone"}
    if missing := sorted({r["seed"] for r in runs} - lone):
        raise DeploymentError(f"--runs: no lone robots' runs for seed(s) {missing}: expected whole benches' runs")
    return runs


def bench_collective(seeds: int = 3, first_seed: int = 1, ticks: int | None = None, every: int = 50,
                     before: int = 2000, workers: int = 2, skip_food: bool = False, scale_ticks: int = 200,
                     keep: str | None = None, plot: str | None = None, runs_from: list[str] | None = None) -> dict:
    if runs_from:  # the figures of kept runs: no new runs, no food or scale figures
        runs = load_runs(runs_from)
        seed_list, skip_food, scale_ticks = sorted({r["seed"] for r in runs}), True, 0
    else:
        seed_list = list(range(first_seed, first_seed + seeds))
        runs = _learning_runs(seed_list, ticks, every, before, workers)
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        (Path(keep) / "runs.json").write_text(json.dumps(runs))

    learned = learned_ticks(runs)
    res = {"criterion": "ticks until the robot's cost per step over its four gaits (each gait's 20-step "
                        "rolling mean, averaged) stays within 10% of what a robot learning alone typically ends "
                        "at (the median over the seed's lone robots of their final cost over the four gaits)",
           **_tick_figures(runs, learned["per_run"]), "levels": learned["levels"],
           "strict": _tick_figures(runs, [r["converged"] for r in runs])}
    # learning curves: per schedule round, the median over the robots of their mean cost per step
    def curves_of(kind, k=None, robots=None):
        return [c for r in runs if r["kind"] == kind and (k is None or r["extra"] == k or kind in ("alone", "newcomer"))
                for name, c in r["curves"].items() if robots is None or name in robots]

    def med_curve(cs):
        return [None if not [c[i] for c in cs if c[i] is not None] else
                round(statistics.median(c[i] for c in cs if c[i] is not None), 3) for i in range(len(cs[0]))] \
            if cs else []

    curve = {"alone": med_curve(curves_of("alone")), "shared_2": med_curve(curves_of("shared", 2)),
             "shared_4": med_curve(curves_of("shared", 4)), "shared_rotated_4": med_curve(curves_of("rotated", 4)),
             "newcomer": med_curve(curves_of("newcomer", robots={"r3"}))}
    res["cost_per_step_by_round"] = curve
    if plot:
        plot_learning(runs, learned["levels"], Path(plot))
    res["strict"]["per_gait"] = [[r["kind"], r["k"], r["seed"], r["gaits"]] for r in runs]
    res["collective_food_rate_ratio"] = None
    if not skip_food:
        try:
            from deploy.bench.collective_food import food_rate_ratio
        except ImportError:
            res["collective_food"] = "deploy/bench/collective_food.py is not installed"
        else:
            food = food_rate_ratio(len(seed_list), seed_list[0])
            res["collective_food_rate_ratio"] = food.get("collective_food_rate_ratio")
            res["collective_food"] = food
    res["scale"] = _scale(scale_ticks, every) if scale_ticks else None
    res.update({"runs_from": runs_from, "seeds": seed_list, "ticks": ticks or load_deployment(PAPER).phases[0].ticks, "every": every,
                "before": before, "wall_s_runs": [[r["kind"], r["k"], r["seed"], r["wall_s"]] for r in runs]})
    return res


def _run(a) -> dict:
    return bench_collective(seeds=a.seeds, first_seed=a.first_seed, ticks=a.ticks, every=a.every, before=a.before,
                            skip_food=a.skip_food, scale_ticks=a.scale_ticks, keep=a.keep, plot=a.plot,
                            runs_from=a.runs)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "collective", "robots sharing what they learn: ticks to converge alone and shared, "
                                      "a newcomer against from scratch, the cost of 1-8 robots", _run)
    sp.add_argument("--seeds", type=int, default=3, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks of the learning phase (default paper.toml's)")
    sp.add_argument("--every", type=int, default=50, help="ticks between exchanges")
    sp.add_argument("--before", type=int, default=2000, help="ticks the others learn before the newcomer joins")
    sp.add_argument("--scale-ticks", type=int, default=200, help="ticks of each scale run (0: no scale runs)")
    sp.add_argument("--skip-food", action="store_true",
                    help="leave out the food figure (dacs bench collective_food measures it alone)")
    sp.add_argument("--keep", metavar="DIR", default=None,
                    help="write every run's step costs to DIR/runs.json")
    sp.add_argument("--plot", metavar="FILE", default=None, help="draw the learning curves into FILE (PNG)")
    sp.add_argument("--runs", metavar="RUNS_JSON", nargs="+", default=None,
                    help="the figures of kept runs (--keep DIR's runs.json, several pooled) instead of new runs; "
                         "no food or scale figures")

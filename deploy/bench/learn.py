"""``dacs bench learn``: ticks until all four gaits converged, over seeds.

Each seed runs ``deploy/paper.toml`` (or ``--file``) in-process: by default its
first (intact) phase only, with ``--all-phases`` every phase (intact and
crippled). ``--ticks`` scales the phases run, as ``dacs up --ticks`` does.
``--set LEVEL.KEY=VALUE`` (repeatable) overrides one level parameter for the
sweep, e.g. ``--set gait.period_ticks=400`` or ``--set locomotion.learner.eta=0.3``
(VALUE is read as TOML, else taken as a string). A gait's convergence tick is
the definition of ``services.abm.costs``; a seed's figure per phase is the
last of its four gaits' (None if one did not converge), and its figure overall
(``ticks_to_converge``, ``median``, ``converged_all``) the latest over the
phases run. ``median`` counts a seed that did not converge as converging
later than every other (so it is a tick once more than half the seeds converged,
else None). ``phases`` has the same per phase, with each gait's counts and
mean final cost.

``--plot FILE`` draws the seeds' learning curves into FILE (PNG): per phase and
gait, the median over the seeds of the mean cost per performed step in each round
of the drive's schedule (``schedule_window``: paper.toml's 4 gaits x 200 ticks, so
one period of every gait per point), with the band between the seeds' quartiles;
every run's windows are in the JSON (``runs[].phases.<name>.curve``, and
``window``).

**Against the hand-written trots.** Each gait-phase is also measured against the scripted
trots (``deploy/scripted_gaits.toml``'s gaits) walked under the same drive, phases, faults
and world, judged and costed the same way (:func:`scripted_reference`, run once per world
file and run shape and cached under ``$XDG_CACHE_HOME/dacs``, keyed by the world file's
hash): ``ticks_to_level``, the first tick (from the phase's start) from which the gait's
20-step rolling cost per step stays within ``LEVEL`` (1.5) times the trot's final cost;
``cost_vs_scripted`` and ``progress_vs_scripted``, the late cost per step and late net
progress per 100 ticks over the trot's. Per phase and overall: their medians over seeds
and gaits (a gait that never reached the level ranks after every tick), and
``seeds_all_at_level``. The main job's criterion (a gait's cost within 10% of its own
final) is under ``strict``.

``--frozen`` then replays, per seed and phase, the policy learned by that
phase's end, frozen (greedy, no exploration, no learning: ``locomotion.frozen``,
``--init``), for as many ticks and in the same conditions (that phase's faults),
and judges it by the same criterion: ``phases.<name>.frozen`` has its
per-gait convergence ticks. A fixed policy's step costs still scatter with the
physics, so this is how far the criterion can be met at all.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import statistics
import sys
import tempfile
import tomllib
import warnings
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from deploy.run.deployment import DeploymentError, load_deployment

PAPER = Path(__file__).resolve().parents[1] / "paper.toml"
SCRIPTED = Path(__file__).resolve().parents[1] / "scripted_gaits.toml"
LEVEL = 1.5  # ticks_to_level: within this factor of the hand-written trot's cost per step


def median_ticks(ticks: list) -> float | None:
    """The median of convergence ticks, a None (not converged) ranking after every
    tick: None when the middle of the sorted list is not converged."""
    if not ticks:
        return None
    inf = float("inf")
    m = statistics.median(inf if t is None else t for t in ticks)
    return None if m == inf else m


def schedule_window(dep) -> int:
    """Ticks of one round of the first robot's gait drive schedule (every gait once):
    the window of the learning curves, so that each point holds one period of each gait."""
    from services.levels.gait_drive import GaitDriveLevel

    drive = dep.robots[0].judge   # the level above locomotion
    cfg = GaitDriveLevel(drive.params if drive else {}, 0).cfg   # the drive's own parameters
    return cfg.period_ticks * len(cfg.order)


def cost_curve(steps: list[dict], phase: int, start: int, ticks: int, window: int) -> dict:
    """Per gait, the mean cost of the steps performed in each window of ``window``
    ticks of the phase (ticks from ``start``; None for a window without a step)."""
    from services.levels.gait_drive import MODES

    n = -(-ticks // window)
    out = {}
    for g in MODES:
        sums, counts = [0.0] * n, [0] * n
        for st in steps:
            if int(st["phase"]) == phase and st["command"] == g:
                k = min((int(st["tick"]) - start) // window, n - 1)
                sums[k] += float(st["cost"])
                counts[k] += 1
        out[g] = [round(x / c, 3) if c else None for x, c in zip(sums, counts)]
    return out


def plot_curves(result: dict, path: Path) -> None:
    """The seeds' learning curves of a ``bench_learn`` result: one panel per phase,
    per gait the median over the seeds (line) and their quartiles (band), the
    hand-written trot's cost (dashed) and the level against it (dotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from deploy.reports.paper import COLOURS

    names = list(result["phases"])
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4), squeeze=False, sharey=True)
    for ax, name in zip(axes[0], names):
        for g, colour in COLOURS.items():
            rows = [r["phases"][name]["curve"][g] for r in result["runs"]]
            a = np.array([[np.nan if v is None else v for v in row] for row in rows], dtype=float)
            if not np.isfinite(a).any():
                continue
            x = (np.arange(a.shape[1]) + 0.5) * result["window"]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a window no seed stepped in
                q1, med, q3 = np.nanpercentile(a, [25, 50, 75], axis=0)
            ax.plot(x, med, color=colour, label=g, marker=".", ms=3)
            ax.fill_between(x, q1, q3, color=colour, alpha=0.15)
            trot = result.get("scripted", {}).get(name, {}).get(g, {}).get("cost")
            if trot:   # the hand-written trot's cost per step, and the level (LEVEL x) it is measured against
                ax.axhline(trot, color=colour, ls="--", lw=0.8)
                ax.axhline(trot * result.get("level", LEVEL), color=colour, ls=":", lw=0.6)
        ax.set_yscale("log")
        ax.set_xlabel(f"tick of the phase (windows of {result['window']})")
        ax.set_title(f"phase '{name}'")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("cost per performed step")
    axes[0][0].legend()
    seeds = result["seeds"]
    fig.suptitle(f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]}): median and quartiles"
                 + ("; dashed: the hand-written trot, dotted: its level" if result.get("scripted") else "")
                 + (f", {' '.join(result['overrides'])}" if result["overrides"] else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _frozen(dep, learned: Path, tmp: Path) -> dict:
    """Per phase of ``dep`` run into ``learned``: the convergence ticks per gait of its
    end-of-phase policy, frozen, replayed alone for the phase's ticks."""
    from deploy.reports.analysis import analyse
    from deploy.run.inproc import run_inproc

    out = {}
    for i, phase in enumerate(dep.phases):
        last = i == len(dep.phases) - 1  # its policy is in the final checkpoints
        rep = dep.with_overrides(sets=["locomotion.frozen=true"], init_from=str(learned),
                                 init_phase=None if last else i)
        rep.phases = [phase]
        run_inproc(rep, tmp / f"frozen{i}")
        ph = analyse(rep, tmp / f"frozen{i}")["phases"][phase.name]
        out[phase.name] = {"converged_all_at_tick": ph["converged_all_at_tick"],
                           "gaits": {g: v["converged_at_tick"] for g, v in ph["gaits"].items()},
                           "final": {g: v["final_cost_per_step"] for g, v in ph["gaits"].items()},
                           "late_progress": {g: v.get("late_progress_per_100_ticks") for g, v in ph["gaits"].items()}}
    return out


def _scripted_twin(dep):
    """``dep`` with its first robot's bottom level walking the hand-written trots of
    deploy/scripted_gaits.toml (plugin ``gait_script``), every other level as it is."""
    import copy

    gaits = tomllib.loads(SCRIPTED.read_text())["robots"][0]["levels"][0]["params"]["gaits"]
    twin = copy.deepcopy(dep)
    twin.robots = twin.robots[:1]
    twin.collectives, twin.sharing = [], None
    bottom = twin.robots[0].levels[0]
    bottom.plugin, bottom.params = "gait_script", {"gaits": gaits}
    return twin


def _reference_key(twin) -> str:
    world = Path(twin.world_file).read_bytes() if twin.world_file else b""
    shape = {"phases": [[p.name, p.ticks, p.faults] for p in twin.phases],
             "levels": [[lv.plugin, lv.params] for lv in twin.robots[0].levels], "v": 1}
    h = hashlib.sha256(world + json.dumps(shape, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def scripted_reference(dep, cache: Path | None = None) -> dict:
    """Per phase and gait, the hand-written trot's final cost per step and late net
    progress per 100 ticks in ``dep``'s world, phases and drive; cached in ``cache``
    (default ``$XDG_CACHE_HOME/dacs``, else ``~/.cache/dacs``) by the world file's and the
    run shape's hash."""
    from deploy.reports.analysis import analyse
    from deploy.run.inproc import run_inproc

    twin = _scripted_twin(dep)
    cache = Path(cache) if cache else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dacs"
    path = cache / f"scripted-trots-{_reference_key(twin)}.json"
    if path.is_file():
        return json.loads(path.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        run_inproc(twin, Path(tmp) / "scripted")
        s = analyse(twin, Path(tmp) / "scripted")
    ref = {name: {g: {"cost": v["final_cost_per_step"], "progress": v.get("late_progress_per_100_ticks")}
                  for g, v in ph["gaits"].items()} for name, ph in s["phases"].items()}
    cache.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_suffix(".tmp")
    tmp_path.write_text(json.dumps(ref, indent=1))
    tmp_path.replace(path)   # never half-written
    return ref


def _ratio(a, b) -> float | None:
    return None if a is None or not b else round(a / b, 3)


def against_scripted(steps: list[dict], phase: int, start: int, ref: dict, final: dict, progress: dict) -> dict:
    """One phase's gaits against the trots' ``ref`` (:func:`scripted_reference`'s for the phase)."""
    from services.abm.costs import reached_at

    out = {"ticks_to_level": {}, "cost_vs_scripted": {}, "progress_vs_scripted": {}}
    for g, r in ref.items():
        mine = [st for st in steps if int(st["phase"]) == phase and st["command"] == g]
        ticks = [int(st["tick"]) - start for st in mine]
        costs = [float(st["cost"]) for st in mine]
        out["ticks_to_level"][g] = (reached_at(ticks, costs, r["cost"], tol=LEVEL - 1.0)
                                    if r["cost"] is not None else None)
        out["cost_vs_scripted"][g] = _ratio(final[g], r["cost"])
        out["progress_vs_scripted"][g] = _ratio(progress[g], r["progress"])
    return out


def _one(args) -> dict:
    path, seed, ticks, overrides, all_phases, world, frozen, ref = args
    from deploy.reports.analysis import analyse
    from deploy.run.inproc import run_inproc

    dep = load_deployment(path).with_overrides(sets=overrides)
    if not all_phases:
        dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=seed, ticks=ticks, world_file=world)
    with tempfile.TemporaryDirectory() as tmp:
        run_inproc(dep, Path(tmp) / "learn")
        s = analyse(dep, Path(tmp) / "learn")
        with open(Path(tmp) / "learn" / "steps.csv", newline="") as f:
            steps = list(csv.DictReader(f))
        replay = _frozen(dep, Path(tmp) / "learn", Path(tmp)) if frozen else {}
    starts = [sum(p.ticks for p in dep.phases[:i]) for i in range(len(dep.phases))]
    return {"seed": seed, "phases": {
        name: {"converged_all_at_tick": ph["converged_all_at_tick"],
               "gaits": {g: v["converged_at_tick"] for g, v in ph["gaits"].items()},
               "steps": {g: v["steps"] for g, v in ph["gaits"].items()},
               "final": {g: v["final_cost_per_step"] for g, v in ph["gaits"].items()},
               "late_progress": {g: v.get("late_progress_per_100_ticks") for g, v in ph["gaits"].items()},
               "cycle_settled": {g: v.get("cycle_settled_at_tick") for g, v in ph["gaits"].items()},
               "transitions": ph["transitions"],
               "curve": cost_curve(steps, i, starts[i], dep.phases[i].ticks, schedule_window(dep)),
               **against_scripted(steps, i, starts[i], ref[name],
                                  {g: v["final_cost_per_step"] for g, v in ph["gaits"].items()},
                                  {g: v.get("late_progress_per_100_ticks") for g, v in ph["gaits"].items()}),
               **({"frozen": replay[name]} if frozen else {})}
        for i, (name, ph) in enumerate(s["phases"].items())}}


def bench_learn(seeds: int = 5, ticks: int | None = None, path: Path = PAPER, workers: int = 2,
                overrides: list[str] = (), all_phases: bool = False, first_seed: int = 1,
                world: str | None = None, frozen: bool = False, plot: Path | None = None,
                cache: Path | None = None) -> dict:
    overrides = list(overrides)
    if plot is not None and not Path(plot).resolve().parent.is_dir():
        raise DeploymentError(f"--plot {plot}: expected a file in an existing folder")
    # a bad --set, --world or --plot stops here, before any run
    base = load_deployment(path).with_overrides(sets=overrides, world_file=world)
    phases = base.phases if all_phases else base.phases[:1]
    shaped = base.with_overrides(ticks=ticks)
    shaped.phases = shaped.phases if all_phases else shaped.phases[:1]
    print("bench learn: the hand-written trots' reference (cached per world)", file=sys.stderr, flush=True)
    ref = scripted_reference(shaped, cache)
    jobs = [(str(path), s, ticks, overrides, all_phases, world, frozen, ref)
            for s in range(first_seed, first_seed + seeds)]
    runs = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
        for r in ex.map(_one, jobs):  # progress on stderr: stdout's last line stays the JSON
            runs.append(r)
            for name, ph in r["phases"].items():
                print(f"bench learn: seed {r['seed']} ({len(runs)}/{len(jobs)}) {name}: all four converged at "
                      f"{ph['converged_all_at_tick']}; per gait {ph['gaits']}; final {ph['final']}; "
                      f"at the trots' level x{LEVEL} from {ph['ticks_to_level']}",
                      file=sys.stderr, flush=True)
    # a seed's figure over the phases run: the latest of their all-four convergence
    # ticks (each from its phase's start), None if some gait of some phase did not converge
    per_seed = [None if any(ph["converged_all_at_tick"] is None for ph in r["phases"].values())
                else max(ph["converged_all_at_tick"] for ph in r["phases"].values()) for r in runs]
    done = [x for x in per_seed if x is not None]
    level_ticks = {p.name: [t for r in runs for t in r["phases"][p.name]["ticks_to_level"].values()] for p in phases}
    ratios = {k: {p.name: [x for r in runs for x in r["phases"][p.name][k].values() if x is not None] for p in phases}
              for k in ("cost_vs_scripted", "progress_vs_scripted")}

    def _med(xs):
        return round(statistics.median(xs), 3) if xs else None
    out = {"ticks_to_level": {**{n: median_ticks(v) for n, v in level_ticks.items()},
                              "all": median_ticks([t for v in level_ticks.values() for t in v])},
           "cost_vs_scripted": {**{n: _med(v) for n, v in ratios["cost_vs_scripted"].items()},
                                "all": _med([x for v in ratios["cost_vs_scripted"].values() for x in v])},
           "progress_vs_scripted": {**{n: _med(v) for n, v in ratios["progress_vs_scripted"].items()},
                                    "all": _med([x for v in ratios["progress_vs_scripted"].values() for x in v])},
           "seeds_all_at_level": sum(all(t is not None for ph in r["phases"].values()
                                         for t in ph["ticks_to_level"].values()) for r in runs),
           "level": LEVEL, "scripted": ref,
           "strict": {"ticks_to_converge": per_seed, "median": median_ticks(per_seed),
                      "converged_all": bool(runs) and len(done) == len(per_seed)},
           "file": str(path), "world": base.world_file, "overrides": overrides, "seeds": [r["seed"] for r in runs],
           "ticks_per_run": ticks or sum(p.ticks for p in phases), "window": schedule_window(base),
           "phases": {}, "runs": runs}
    for p in phases:
        t = [r["phases"][p.name]["converged_all_at_tick"] for r in runs]
        done = [x for x in t if x is not None]
        gaits = runs[0]["phases"][p.name]["gaits"] if runs else {}
        out["phases"][p.name] = {
            "ticks_to_converge": t, "converged_all": len(done) == len(t),
            "median": median_ticks(t),
            "median_of_converged": statistics.median(done) if done else None,
            "ticks_to_level": {g: [r["phases"][p.name]["ticks_to_level"][g] for r in runs] for g in gaits},
            "gaits_converged": {g: sum(r["phases"][p.name]["gaits"][g] is not None for r in runs) for g in gaits},
            "mean_final_cost": {g: round(statistics.mean(r["phases"][p.name]["final"][g] or 0.0 for r in runs), 2)
                                for g in gaits},
            # cm (forward, backward) or degrees (left, right) along the gait per 100 ticks, last 20% of the phase
            "mean_late_progress": {g: round(statistics.mean(r["phases"][p.name]["late_progress"][g] or 0.0
                                                            for r in runs), 2) for g in gaits},
            # per gait, over the seeds: from which tick (from the phase's start) its gait periods walked
            # the same cycle as its last (deploy.reports.analysis.cycle_settled); None: the last had no cycle
            "cycle_settled": {g: [r["phases"][p.name]["cycle_settled"][g] for r in runs] for g in gaits}}
        if frozen:
            fr = [r["phases"][p.name]["frozen"] for r in runs]
            out["phases"][p.name]["frozen"] = {
                "ticks_to_converge": [f["converged_all_at_tick"] for f in fr],
                "gaits_converged": {g: sum(f["gaits"][g] is not None for f in fr) for g in gaits},
                "gaits": {g: [f["gaits"][g] for f in fr] for g in gaits},
                "mean_late_progress": {g: round(statistics.mean(f["late_progress"][g] or 0.0 for f in fr), 2)
                                       for g in gaits}}
    if plot is not None:
        plot_curves(out, Path(plot))
        out["plot"] = str(plot)
    return out


def _run(a) -> dict:
    kw = {"path": Path(a.file)} if a.file else {}
    return bench_learn(seeds=a.seeds, ticks=a.ticks, overrides=a.overrides, all_phases=a.all_phases,
                       first_seed=a.first_seed, world=a.world, frozen=a.frozen, plot=a.plot, **kw)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "learn", "learning sweeps of the main job, in-process, 2 seeds at a time", _run)
    sp.add_argument("--seeds", type=int, default=5, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run")
    sp.add_argument("--file", default=None, help="deployment file (default deploy/paper.toml)")
    sp.add_argument("--world", default=None, help="world file (TOML) instead of the deployment's")
    sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="LEVEL.KEY=VALUE",
                    help="override a level parameter (repeatable)")
    sp.add_argument("--all-phases", action="store_true", help="run every phase, not only the first")
    sp.add_argument("--frozen", action="store_true",
                    help="also replay each phase's learned policy frozen, judged the same way")
    sp.add_argument("--plot", default=None, metavar="FILE.png",
                    help="draw the seeds' learning curves (median and quartiles per gait) into FILE.png")

"""``dacs bench forage``: the navigation ABM against a random and a hand-written navigator.

Per seed: the locomotion ABM first learns its gaits under the gait drive
(``deploy/paper.toml``'s intact phase, ``--pretrain`` ticks; 0: every level
learns from scratch), then
``deploy/forage.toml`` runs three times from that locomotion (``--init``),
once per navigator over the same locomotion, world and seed:
``navigation`` (the ABM), ``navigation_steer`` (turn toward the smell, then
walk) and ``navigation_random``. Each run has the forage file's phases:
intact, then severe (an actuator failure that makes a gait impossible).

``--restore`` ticks (default 5,000) then follow with the severe phase's
actuators restored (``restored`` in the JSON: the food rates and the learned
navigator's recovery to 0.8 of its intact rate).

Unless ``--skip-scratch``, per seed the learned and the scripted navigator also
run with no pretrained locomotion (every level learns from scratch, as ``dacs up
deploy/forage.toml`` does by default) over the forage file's intact phase only,
as long as in the pretrained runs (``scratch`` in the JSON; with ``--pretrain 0``
the main runs' intact phases are those runs already, and are not run again).

All runs of all seeds share one pool of ``--workers`` processes (default: the
CPU count): a seed's three pretrained runs start as soon as its gait
pretraining is done, the scratch runs at once; a line on stderr per finished
run (its food rates, its own and the bench's elapsed seconds).

Figures per run and phase, from the hunger drive's and the navigator's traces:
food eaten, falls and wall-contact ticks per 1,000 ticks over the last
``late`` fraction of the phase (the learned navigator is still learning
before); ``command_shares``: the share of those late ticks each locomotion
command was in force (the navigator's ``action``; :func:`command_shares`);
``stuck_episodes``: stretches of more than 1,000 ticks without a meal in
which the body stayed within 0.5 m (:func:`deploy.reports.forage_measures.stuck_stretches`); ``ticks_to_90``:
the first tick (from the phase's start) at which
the learned navigator's food rate over the last ``window`` ticks reaches 90%
of the hand-written one's late rate; after the severe fault,
``recovery_ticks``: the first tick of the severe phase at which that rolling
rate is back at 0.8 of the learned navigator's intact late rate. The JSON's
top-level figures are medians over seeds; ``runs`` has each seed's.

The command the severe fault removes (``severe.lost_command``) is measured,
once per bench run, by :mod:`deploy.bench.fault_survey` on the severe phase's faults:
the scripted trot whose rate falls most relative to the intact robot's (1.5 s of
physics alone, 2-3 s beside the runs), in the survey's world,
``world/flat_anchor_no_traction.toml``, whose physics the forage world has (in the
forage yard itself the backward trot from the start pose runs into the west wall). ``severe.lost_command_share``,
``intact.lost_command_share`` (and ``restored.``): the learned navigator's late
share of that command, medians over seeds.

``--plot FILE.png``: meals per 1,000 ticks over the run (a trailing window of
``--plot-window`` ticks, at most a quarter of the run) per navigator, the median
over seeds and each seed's, the phases marked; and the learned navigator's
command shares per phase.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path

from services.levels.progress import JudgeParams

from deploy.run.deployment import DeploymentError, load_deployment
from deploy.reports.forage_measures import PLOT_WINDOW, command_shares, plot_window, rolling_first, stuck_episodes
from deploy.bench.learn import median_ticks

HERE = Path(__file__).resolve().parents[1]
NAVIGATORS = ("navigation", "navigation_steer", "navigation_random")
SHORT = {"navigation": "learned", "navigation_steer": "scripted", "navigation_random": "random"}


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def lost_mode(ratios: Mapping[str, float]) -> str | None:
    """The mode whose rate fell most relative to intact: the least ratio (a NaN
    ratio, an intact rate that was not the right way, does not count)."""
    ok = {m: r for m, r in ratios.items() if r is not None and not math.isnan(r)}
    return min(ok, key=ok.get) if ok else None


def severe_faults(dep, robot: str = "r0") -> list[tuple[int, str]]:
    """The actuators (leg, direction) the second phase disables on ``robot``."""
    return [(int(f["leg"]), f["direction"]) for f in dep.phases[1].faults
            if f.get("robot", robot) == robot and f.get("disabled", True)]


def lost_command(dep) -> dict:
    """``{"command", "ratios", "faults", "seconds"}``: which scripted trot the severe
    phase's faults take away (:mod:`deploy.bench.fault_survey`, the intact robot and that
    fault set only; :func:`lost_mode` of the modes' ratios to intact)."""
    from deploy.bench.fault_survey import MODES, label, survey

    faults = severe_faults(dep)
    t0 = time.monotonic()
    if not faults:
        return {"command": None, "ratios": {}, "faults": "intact", "seconds": 0.0}
    row = survey(sets=[(), tuple(faults)])["rows"][1]
    ratios = {m: round(row["modes"][m]["ratio"], 3) for m in MODES}
    return {"command": lost_mode(ratios), "ratios": ratios, "faults": label(faults),
            "seconds": round(time.monotonic() - t0, 2)}


def survey_lost(dep, into: dict) -> None:
    """:func:`lost_command` of ``dep`` into ``into``, with a line on stderr."""
    into.update(lost_command(dep))
    print(f"bench forage: the severe phase's faults {into['faults']} take away the {into['command']} trot "
          f"(fault survey in {into['seconds']} s; rates relative to intact {into['ratios']})",
          file=sys.stderr, flush=True)


def run_figures(out: Path, dep, late: float) -> dict:
    """Per phase: food, falls and wall-contact ticks per 1,000 late ticks, the late
    command shares, the stuck episodes, and the ticks at which food was eaten (for
    the rolling rates)."""
    hunger = _rows(out / "trace" / "r0.hunger.csv")
    nav = _rows(out / "trace" / "r0.navigation.csv")
    wall = {int(r["tick"]) for r in nav if r.get("wall") == "1"}
    actions = {int(r["tick"]): r.get("action") for r in nav}
    eaten = [int(r["tick"]) for r in hunger if r["performed"] == "1"]
    where = {int(r["tick"]): (float(r["x"]), float(r["y"])) for r in hunger if r.get("x") and r.get("y")}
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
                          "food_total": sum(start <= t < start + p.ticks for t in eaten),
                          "command_shares": command_shares(actions, lo, start + p.ticks),
                          "stuck_episodes": stuck_episodes(eaten, where, start, start + p.ticks)}
        start += p.ticks
    return {"phases": phases, "eaten_ticks": eaten}


def forage_deployment(nav: str, seed: int, ticks: int | None, restore: int, pre_dir: str | None = None,
                      scratch: bool = False):
    """forage.toml with navigator ``nav`` (and a ``restored`` phase of ``restore``
    ticks), ``--ticks`` scaling the phases; ``scratch``: its intact phase only, as
    long as in the full run."""
    from deploy.run.deployment import PhaseDecl

    dep = load_deployment(HERE / "forage.toml")
    if restore:  # a last phase with the severe phase's actuators restored
        severe = dep.phases[1]
        dep.phases.append(PhaseDecl("restored", restore, [{**f, "disabled": False} for f in severe.faults]))
    lv = dep.robots[0].levels[1]
    if nav != lv.plugin:
        judging = {f.name for f in dataclasses.fields(JudgeParams)}   # the same judge of locomotion
        lv.plugin, lv.params = nav, {k: v for k, v in lv.params.items() if k in judging}
    dep = dep.with_overrides(seed=seed, ticks=ticks, init_from=pre_dir)
    if scratch:
        dep.phases = dep.phases[:1]
    return dep


def _forage(args) -> dict:
    seed, nav, ticks, pre_dir, late, out_root, restore, scratch = args
    from deploy.run.inproc import run_inproc

    t0 = time.monotonic()
    dep = forage_deployment(nav, seed, ticks, restore, pre_dir, scratch)
    out = Path(out_root) / f"seed{seed}-{SHORT[nav]}{'-scratch' if scratch else ''}"
    run_inproc(dep, out)
    return {"seed": seed, "navigator": SHORT[nav], "scratch": scratch, **run_figures(out, dep, late),
            "wall_s": round(time.monotonic() - t0, 1)}


def _pretrain(args) -> dict:
    seed, ticks, out_root = args
    from deploy.run.inproc import run_inproc

    t0 = time.monotonic()
    dep = load_deployment(HERE / "paper.toml")
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=seed, ticks=ticks)
    out = Path(out_root) / f"seed{seed}-gaits"
    run_inproc(dep, out)
    return {"seed": seed, "dir": str(out), "wall_s": round(time.monotonic() - t0, 1)}


def _med(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return None if not xs else statistics.median(xs)


def _describe(r: dict) -> tuple[str, str]:
    """A finished forage run's name and figures on its stderr line."""
    return (f"{r['navigator']}{' from scratch' if r['scratch'] else ''}",
            ", ".join(f"{k} {v['food_per_1000']}" for k, v in r["phases"].items()) + " food per 1,000 late ticks")


def run_jobs(pretrain_jobs: list, ready_jobs: list, scratch_jobs: list, after_pretrain, workers: int,
             t0: float, total: int, while_running=None, run=None, describe=_describe,
             bench: str = "forage") -> tuple[dict, list]:
    """All runs in one pool of ``workers`` processes, at most ``workers`` submitted at
    once so that this order holds: gait pretraining first (it unlocks its seed's
    runs), then the pretrained runs of the seeds ready (``ready_jobs``, and
    ``after_pretrain(seed, folder)``'s once a seed's pretraining is done), then the
    scratch runs. ``while_running()`` runs in this process once the first jobs are
    submitted. ``run``: the function of a run's job (default: a forage run), ``describe(result)``
    its name and figures on the line on stderr per finished job (of ``total``), under ``bench``'s
    name. Returns (the pretrained folders by seed, the runs' results in the order they finished)."""
    run = _forage if run is None else run
    pending_pre, ready, pending_scratch = list(pretrain_jobs), list(ready_jobs), list(scratch_jobs)
    pre, results, running, done_n = {}, [], {}, 0
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        def fill() -> None:
            while len(running) < workers and (pending_pre or ready or pending_scratch):
                if pending_pre:
                    running[pool.submit(_pretrain, pending_pre.pop(0))] = "pretrain"
                else:
                    running[pool.submit(run, (ready or pending_scratch).pop(0))] = "run"

        fill()
        if while_running is not None:
            while_running()
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                kind = running.pop(f)
                r = f.result()
                done_n += 1
                el = time.monotonic() - t0
                if kind == "pretrain":
                    pre[r["seed"]] = r["dir"]
                    jobs = after_pretrain(r["seed"], r["dir"])
                    ready.extend(jobs)
                    print(f"bench {bench}: [{done_n}/{total}] seed {r['seed']} locomotion pretrained in "
                          f"{r['wall_s']:.0f} s (elapsed {el:.0f} s)", file=sys.stderr, flush=True)
                else:
                    results.append(r)
                    name, figures = describe(r)
                    print(f"bench {bench}: [{done_n}/{total}] seed {r['seed']} {name} in {r['wall_s']:.0f} s "
                          f"(elapsed {el:.0f} s): {figures}", file=sys.stderr, flush=True)
            fill()
    return pre, results


def _shares_median(runs: list, key: str, command: str | None) -> float | None:
    if command is None:
        return None
    return _med([(r.get(key) or {}).get("command_shares", {}).get(command) for r in runs])


def _stuck_median(runs: list, ph: str) -> dict:
    return {n: _med([r[f"{n}_{ph}"]["stuck_episodes"] for r in runs]) for n in ("learned", "scripted", "random")}


def bench_forage(seeds: int = 3, first_seed: int = 1, ticks: int | None = None, pretrain: int = 8000,
                 late: float = 0.25, window: int = 4000, workers: int | None = None, keep: str | None = None,
                 restore: int = 5000, scratch: bool = True, plot: Path | None = None,
                 plot_window_ticks: int = PLOT_WINDOW) -> dict:
    t0 = time.monotonic()
    workers = max(1, workers or os.cpu_count() or 1)
    if plot is not None and not Path(plot).resolve().parent.is_dir():
        raise DeploymentError(f"--plot {plot}: expected a file in an existing folder")
    seeds_ = list(range(first_seed, first_seed + seeds))
    base = forage_deployment("navigation", first_seed, ticks, restore)  # the phases as every run has them
    lost: dict = {}
    pre_jobs = []
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or tmp

        def runs_of(seed: int, pre_dir: str | None) -> list:
            return [(seed, nav, ticks, pre_dir, late, root, restore, False) for nav in NAVIGATORS]

        if pretrain:
            pre_jobs, ready = [(s, pretrain, root) for s in seeds_], []
        else:  # every level learns from scratch
            ready = [j for s in seeds_ for j in runs_of(s, None)]
        # with no pretraining the pretrained runs' intact phases are the scratch runs already (same seed)
        scratch_jobs = [(s, nav, ticks, None, late, root, restore, True) for s in seeds_
                        for nav in NAVIGATORS[:2]] if scratch and pretrain else []
        total = len(pre_jobs) + len(seeds_) * len(NAVIGATORS) + len(scratch_jobs)
        _, results = run_jobs(pre_jobs, ready, scratch_jobs, runs_of, min(workers, total), t0, total,
                              while_running=lambda: survey_lost(base, lost))
    full = [r for r in results if not r["scratch"]]
    names = list(full[0]["phases"])
    intact, severe = names[:2]
    runs = []
    for s in seeds_:
        by = {r["navigator"]: r for r in full if r["seed"] == s}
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
        if scratch:
            sc = {r["navigator"]: r["phases"][intact] for r in (results if pretrain else full)
                  if r["scratch"] == bool(pretrain) and r["seed"] == s}
            a, b = sc["learned"]["food_per_1000"], sc["scripted"]["food_per_1000"]
            runs[-1]["scratch"] = {
                **{n: {k: v for k, v in sc[n].items() if k not in ("start", "ticks")} for n in ("learned", "scripted")},
                "ratio": round(a / b, 3) if b else None}
    med = lambda key, ph, f: _med([r[f"{key}_{ph}"][f] for r in runs])  # noqa: E731
    cmd = lost["command"]
    out = {
        "benchmark": "forage", "seeds": seeds_, "pretrain_ticks": pretrain, "late_fraction": late, "window": window,
        "phase_ticks": {p.name: p.ticks for p in base.phases},
        "learned_food_per_1000": med("learned", intact, "food_per_1000"),
        "random_food_per_1000": med("random", intact, "food_per_1000"),
        "scripted_food_per_1000": med("scripted", intact, "food_per_1000"),
        "learned_falls_per_1000": med("learned", intact, "falls_per_1000"),
        "learned_wall_ticks_per_1000": med("learned", intact, "wall_ticks_per_1000"),
        "ticks_to_90": median_ticks([r["ticks_to_90"] for r in runs]),
        "stuck_episodes": _stuck_median(runs, intact),
        "intact": {"lost_command_share": _shares_median(runs, f"learned_{intact}", cmd)},
        "severe": {"learned_food_per_1000": med("learned", severe, "food_per_1000"),
                   "scripted_food_per_1000": med("scripted", severe, "food_per_1000"),
                   "random_food_per_1000": med("random", severe, "food_per_1000"),
                   "recovery_ticks": median_ticks([r["recovery_ticks"] for r in runs]),
                   "lost_command": cmd, "lost_command_share": _shares_median(runs, f"learned_{severe}", cmd),
                   "lost_command_survey": {"faults": lost["faults"], "ratios": lost["ratios"]},
                   "stuck_episodes": _stuck_median(runs, severe)},
        **({"restored": {"learned_food_per_1000": med("learned", "restored", "food_per_1000"),
                         "scripted_food_per_1000": med("scripted", "restored", "food_per_1000"),
                         "random_food_per_1000": med("random", "restored", "food_per_1000"),
                         "recovery_ticks": median_ticks([r.get("restored_recovery_ticks") for r in runs]),
                         "lost_command_share": _shares_median(runs, "learned_restored", cmd),
                         "stuck_episodes": _stuck_median(runs, "restored")}}
           if restore else {}),
    }
    if scratch:
        a = _med([r["scratch"]["learned"]["food_per_1000"] for r in runs])
        b = _med([r["scratch"]["scripted"]["food_per_1000"] for r in runs])
        out["scratch"] = {"ticks": base.phases[0].ticks, "learned_food_per_1000": a, "scripted_food_per_1000": b,
                          "ratio": round(a / b, 3) if b else None}
    out["runs"] = runs
    if plot is not None:
        from deploy.reports.forage import fault_note

        w = plot_window(base.ticks, plot_window_ticks)
        plot_forage(out, {n: [next(r["eaten_ticks"] for r in full if r["seed"] == s and r["navigator"] == n)
                              for s in seeds_] for n in ("learned", "scripted", "random")},
                    [(p.name, sum(q.ticks for q in base.phases[:i]), p.ticks) for i, p in enumerate(base.phases)],
                    Path(plot), w, notes={p.name: fault_note(p) for p in base.phases})
        out["plot"] = str(plot)
    out["workers"] = workers
    out["elapsed_s"] = round(time.monotonic() - t0, 1)
    return out


def plot_forage(result: dict, eaten: dict[str, list[list[int]]], phases: list[tuple[str, int, int]],
                path: Path, window: int, notes: dict[str, str] | None = None) -> None:
    """The bench's figure into ``path`` (PNG): (a) meals per 1,000 ticks over the run
    (trailing ``window`` ticks) per navigator, the median over seeds and each seed's
    (``eaten``: per navigator, per seed, the ticks of its meals), the phases
    (``(name, start, ticks)``) marked, ``notes[name]`` written by them; (b) the
    learned navigator's command shares per phase, late in the phase (median over
    seeds; whiskers: the seeds' range)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from deploy.reports.forage import draw_command_shares, draw_meal_rate

    runs, lost = result["runs"], result["severe"]["lost_command"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 4.8), gridspec_kw={"width_ratios": [2, 1]})
    draw_meal_rate(ax, eaten, phases, window, notes=notes)
    seeds = result["seeds"]
    many = len(seeds) > 1
    ax.set_title("meals per 1,000 ticks" + (f", {len(seeds)} seeds (thick: their median, thin: each seed)"
                                            if many else ""), fontsize=10)
    shares = {name: [r[f"learned_{name}"]["command_shares"] for r in runs] for name, _, _ in phases}
    draw_command_shares(bx, shares, lost=lost)
    bx.set_title(f"learned navigator: commands in force, last {result['late_fraction']:.0%} of each\n"
                 f"phase; the severe fault removes '{lost}'", fontsize=9)
    if many:
        bx.set_ylabel("share of the ticks\n(bars: median over seeds, whiskers: their range)")
    fig.suptitle(f"dacs bench forage: seed{f's {seeds[0]}-{seeds[-1]}' if many else f' {seeds[0]}'}, "
                 f"gaits pretrained {result['pretrain_ticks']} ticks", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "forage", "the navigation ABM against a random and a hand-written navigator",
                   lambda a: bench_forage(seeds=a.seeds, first_seed=a.first_seed, ticks=a.ticks,
                                          pretrain=a.pretrain, restore=a.restore, workers=a.workers,
                                          scratch=not a.skip_scratch, plot=a.plot,
                                          plot_window_ticks=a.plot_window, keep=a.keep))
    sp.add_argument("--seeds", type=int, default=3, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run")
    sp.add_argument("--pretrain", type=int, default=8000,
                    help="ticks of gait training (paper.toml's intact phase) before foraging")
    sp.add_argument("--restore", type=int, default=5000,
                    help="ticks of a last phase with the severe phase's actuators restored (0: none)")
    sp.add_argument("--workers", type=int, default=None,
                    help="processes running the runs of all seeds (default: the CPU count)")
    sp.add_argument("--skip-scratch", action="store_true",
                    help="no runs of the learned and the scripted navigator with locomotion learning from scratch")
    sp.add_argument("--plot", default=None, metavar="FILE.png",
                    help="draw the meal rates over time and the learned navigator's command shares into FILE.png")
    sp.add_argument("--keep", default=None, metavar="DIR",
                    help="keep every run's folder (traces, checkpoints, report) in DIR")
    sp.add_argument("--plot-window", type=int, default=PLOT_WINDOW, metavar="TICKS",
                    help=f"the trailing window of --plot's meal rates (default {PLOT_WINDOW}; "
                         "at most a quarter of the run)")

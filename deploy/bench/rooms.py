"""``dacs bench rooms``: global navigation in a world of rooms, learned against hand-written.

Per seed: the locomotion ABM first learns its gaits under the gait drive
(``deploy/paper.toml``'s intact phase, ``--pretrain`` ticks, as ``dacs bench
forage`` does; 0: every level learns from scratch), then ``deploy/rooms.toml``
(hunger -> global navigation -> local navigation -> locomotion, in
``world/rooms.toml``'s four rooms joined by doorways) runs once per stack from
that locomotion (``--init``), over the same locomotion, world and seed; each
stack is the file with some levels' plugins replaced (a replaced level's
params: ``{}``; :data:`STACKS`):

* ``learned3``: as the file: the local navigation ABM (``navigation_rooms``:
  seek_food, seek_door_k) under the global navigation ABM (``navigation_global``);
* ``learned_global``: the global ABM over the hand-written local navigator
  (``navigation_steer_rooms``: steer at the commanded target, then walk);
* ``scripted3``: the hand-written planner (``navigation_planner``: the first
  doorway of a shortest path in rooms) over ``navigation_steer_rooms``;
* ``scripted2``: no global level: hunger directly over the smell follower
  ``navigation_steer`` (which walks into the wall between it and food in the
  next room);
* ``random``: no global level, ``navigation_random`` (a random locomotion
  command per decision).

Unless ``--skip-scratch``, per seed ``learned3`` also runs with no pretrained
locomotion (every level learns from scratch, as ``dacs up deploy/rooms.toml``
does by default), as long as the others (``scratch`` in the JSON; with
``--pretrain 0`` the ``learned3`` run is that run already, and is not run again).

All runs of all seeds share one pool of ``--workers`` processes (default: the
CPU count): the gait pretraining first, a seed's stacks as soon as its
pretraining is done, then the scratch runs; a line on stderr per finished run
(its food rates and stuck share, its own and the bench's elapsed seconds). The
run folders are ``<root>/seed{S}-{stack}`` (``seed{S}-gaits``: the pretraining),
in a temporary folder unless ``--keep DIR``.

Figures per run, from the hunger drive's trace (meals, the body's position), the
local navigator's (the command in force, its locomotion command, wall contact)
and the global level's (the navigation command it chose), :func:`run_figures`:

* ``food_per_1000``: meals per 1,000 ticks over the last ``--late`` fraction of
  the run (the learned levels are still learning before); ``food_per_1000_run``
  over the whole run; ``food_total``; ``eaten_ticks``, the ticks of the meals;
* ``stuck_share``: the share of the run's ticks on which the robot pressed
  against a wall (local navigation's ``wall``) or was stalled, its body centre
  less than 5 cm from where it was 50 ticks before (:func:`stuck_share`;
  ``stuck_share_late``: over the late ticks);
* ``decisions`` (late ticks): ``global``, the share of the ticks each local
  navigation command (seek_food, seek_door_0..3) was in force (the global
  level's ``action``; None without a global level); ``navigation``, per command
  in force (its ``command``), the share of those ticks of each locomotion
  command (its ``action``; :func:`deploy.reports.forage_measures.command_shares`).

Per seed: ``ticks_to_90``: the first tick at which ``learned3``'s food rate over
the last ``--window`` ticks reaches 90% of that seed's ``scripted3`` late rate
(:func:`~deploy.reports.forage_measures.rolling_first`; None: never);
``scratch.ticks_to_half``: the same for the scratch run and 50%;
``learned3_vs_scripted3``, ``learned3_vs_scripted2``,
``learned_global_vs_scripted3``, ``scratch.ratio``: ratios of late food rates
(None where the denominator is 0). The JSON's top-level figures are medians over
seeds (of the per-seed ratios for the ratios; the ticks by
:func:`deploy.bench.learn.median_ticks`, None ranking last); ``runs`` has each
seed's; ``decisions`` the median late shares of the global level's commands.

``--plot FILE.png``: (a) meals per 1,000 ticks over the run (a trailing window
of ``--plot-window`` ticks, at most a quarter of the run) per stack, the median
over seeds thick and each seed thin; (b) the global level's command shares over
the late ticks for ``learned3``, ``learned_global`` and ``scripted3`` (bars: the
median over seeds, whiskers: their range).
"""
from __future__ import annotations

import math
import os
import statistics
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from deploy.bench.forage import _rows, run_jobs
from deploy.bench.learn import median_ticks
from deploy.reports.forage_measures import PLOT_WINDOW, command_shares, plot_window, rolling_first
from deploy.run.deployment import DeploymentError, load_deployment

HERE = Path(__file__).resolve().parents[1]
ROOMS = HERE / "rooms.toml"
AS_FILE = None  # a level's plugin as deploy/rooms.toml has it (navigation_rooms, navigation_global)
REMOVED = ""    # the global level removed: hunger directly over local navigation
#: stack -> (local navigation's plugin, the global level's)
STACKS: dict[str, tuple[str | None, str | None]] = {
    "learned3": (AS_FILE, AS_FILE),
    "learned_global": ("navigation_steer_rooms", "navigation_global"),
    "scripted3": ("navigation_steer_rooms", "navigation_planner"),
    "scripted2": ("navigation_steer", REMOVED),
    "random": ("navigation_random", REMOVED),
}
#: stacks that keep the global level
THREE = ("learned3", "learned_global", "scripted3")
SCRATCH = "scratch"  # learned3 with every level learning from scratch
STALL_TICKS = 50     # stalled: the body centre moved less than STALL_M over the STALL_TICKS ticks before
STALL_M = 0.05


def _level(dep, name: str):
    for lv in dep.robots[0].levels:
        if lv.name == name:
            return lv
    raise DeploymentError(f"{dep.path}: expected a level {name!r} in robot {dep.robots[0].name!r} "
                          f"(levels: {[lv.name for lv in dep.robots[0].levels]})")


def _check_chain(dep) -> None:
    """Each level's actions are the commands of the level below (the check
    load_deployment makes, again after the plugins are replaced)."""
    from dacs_bus.plugin import load_plugin_class

    lvs = dep.robots[0].levels
    for below, above in zip(lvs, lvs[1:]):
        acts, cmds = tuple(load_plugin_class(above.plugin).actions), tuple(load_plugin_class(below.plugin).commands)
        if acts != cmds:
            raise DeploymentError(f"{above.name} ({above.plugin}) sends {list(acts)} but {below.name} "
                                  f"({below.plugin}) accepts {list(cmds)}")


def rooms_deployment(stack: str, seed: int | None = None, ticks: int | None = None, pre_dir: str | None = None,
                     path: Path = ROOMS):
    """``deploy/rooms.toml`` as stack ``stack`` (:data:`STACKS`) runs it: local
    navigation's and the global level's plugins replaced (params ``{}``;
    :data:`REMOVED`: the global level removed, hunger directly over local navigation),
    ``--ticks`` scaling the run, ``--init pre_dir``."""
    if stack not in STACKS:
        raise DeploymentError(f"stack {stack!r}: expected one of {', '.join(STACKS)}")
    nav, glob = STACKS[stack]
    dep = load_deployment(path)
    robot = dep.robots[0]
    lv = _level(dep, "navigation")
    if nav is not AS_FILE and nav != lv.plugin:
        lv.plugin, lv.params = nav, {}
    g = _level(dep, "global")
    if glob == REMOVED:
        robot.levels = [x for x in robot.levels if x is not g]
    elif glob is not AS_FILE and glob != g.plugin:
        g.plugin, g.params = glob, {}
    _check_chain(dep)
    return dep.with_overrides(seed=seed, ticks=ticks, init_from=pre_dir)


# ---------------------------------------------------------------- figures of one run

def stalled(positions: Mapping[int, Sequence[float]], t: int, lag: int = STALL_TICKS, still_m: float = STALL_M) -> bool:
    """The body centre at tick ``t`` is less than ``still_m`` from where it was ``lag``
    ticks before (False without both positions)."""
    p, q = positions.get(t), positions.get(t - lag)
    return p is not None and q is not None and math.hypot(p[0] - q[0], p[1] - q[1]) < still_m


def stuck_share(wall: Iterable[int], positions: Mapping[int, Sequence[float]], lo: int, hi: int,
                lag: int = STALL_TICKS, still_m: float = STALL_M) -> float | None:
    """The share of the ticks [lo, hi) on which the robot touched a wall (``wall``:
    those ticks) or was :func:`stalled` (None for an empty span)."""
    if hi <= lo:
        return None
    w = set(wall)
    n = sum(1 for t in range(lo, hi) if t in w or stalled(positions, t, lag, still_m))
    return round(n / (hi - lo), 4)


def navigation_decisions(commands: Mapping[int, object], actions: Mapping[int, object], lo: int, hi: int,
                         names: Sequence[str]) -> dict:
    """Per command in force (``commands``: tick -> an index into ``names``), the share
    of its ticks in [lo, hi) of each locomotion command (``actions``)."""
    by: dict[int, list] = {}
    for t, c in commands.items():
        if c not in (None, ""):
            by.setdefault(int(c), []).append((t, actions.get(t)))
    return {name: command_shares(by.get(i, []), lo, hi) for i, name in enumerate(names)}


def run_figures(out: Path, dep, late: float) -> dict:
    """The figures of one run (its folder ``out``, its deployment ``dep``): the food
    rates, the stuck share, the decisions per command (module docstring)."""
    from dacs_bus.plugin import load_plugin_class

    trace = Path(out) / "trace"
    total = dep.ticks
    lo = int(total * (1 - late))
    hunger = _rows(trace / "r0.hunger.csv")
    nav = _rows(trace / "r0.navigation.csv")
    eaten = [int(r["tick"]) for r in hunger if r["performed"] == "1"]
    where = {int(r["tick"]): (float(r["x"]), float(r["y"])) for r in hunger if r.get("x") and r.get("y")}
    wall = [int(r["tick"]) for r in nav if r.get("wall") == "1"]
    levels = {lv.name: lv for lv in dep.robots[0].levels}
    nav_commands = tuple(load_plugin_class(levels["navigation"].plugin).commands)
    glob = None
    if "global" in levels and (trace / "r0.global.csv").is_file():
        g = _rows(trace / "r0.global.csv")
        glob = command_shares({int(r["tick"]): r.get("action") for r in g}, lo, total, nav_commands)
    return {
        "ticks": total, "late_from": lo,
        "food_per_1000": round(1000.0 * sum(lo <= t < total for t in eaten) / max(1, total - lo), 3),
        "food_per_1000_run": round(1000.0 * sum(0 <= t < total for t in eaten) / max(1, total), 3),
        "food_total": sum(0 <= t < total for t in eaten),
        "stuck_share": stuck_share(wall, where, 0, total),
        "stuck_share_late": stuck_share(wall, where, lo, total),
        "decisions": {"global": glob,
                      "navigation": navigation_decisions({int(r["tick"]): r.get("command") for r in nav},
                                                         {int(r["tick"]): r.get("action") for r in nav},
                                                         lo, total, nav_commands)},
        "eaten_ticks": eaten,
    }


# ---------------------------------------------------------------- the runs

def _rooms(args) -> dict:
    seed, stack, ticks, pre_dir, late, out_root, label = args
    from deploy.run.inproc import run_inproc

    t0 = time.monotonic()
    dep = rooms_deployment(stack, seed, ticks, pre_dir)
    out = Path(out_root) / f"seed{seed}-{label}"
    run_inproc(dep, out)
    return {"seed": seed, "stack": label, **run_figures(out, dep, late), "wall_s": round(time.monotonic() - t0, 1)}


def _describe(r: dict) -> tuple[str, str]:
    """A finished run's name and figures on its stderr line."""
    return r["stack"], (f"{r['food_per_1000']} food per 1,000 late ticks ({r['food_per_1000_run']} over the run), "
                        f"stuck {r['stuck_share']}")


def _med(xs: Iterable) -> float | None:
    xs = [x for x in xs if x is not None]
    return None if not xs else statistics.median(xs)


def _ratio(a: float | None, b: float | None) -> float | None:
    return round(a / b, 3) if a is not None and b else None


def _shares_median(shares: list[dict | None]) -> dict | None:
    shares = [s for s in shares if s]
    if not shares:
        return None
    return {c: _med([s.get(c) for s in shares]) for c in shares[0]}


def bench_rooms(seeds: int = 3, first_seed: int = 1, ticks: int | None = None, pretrain: int = 8000,
                late: float = 0.25, window: int = 4000, workers: int | None = None, keep: str | None = None,
                scratch: bool = True, plot: Path | None = None, plot_window_ticks: int = PLOT_WINDOW) -> dict:
    t0 = time.monotonic()
    workers = max(1, workers or os.cpu_count() or 1)
    if not 0 < late <= 1:
        raise DeploymentError(f"--late {late}: expected a fraction in (0, 1]")
    if window < 1:
        raise DeploymentError(f"--window {window}: expected at least 1 tick")
    if plot is not None and not Path(plot).resolve().parent.is_dir():
        raise DeploymentError(f"--plot {plot}: expected a file in an existing folder")
    if keep is not None:
        Path(keep).mkdir(parents=True, exist_ok=True)
    seeds_ = list(range(first_seed, first_seed + seeds))
    base = rooms_deployment("learned3", first_seed, ticks)  # the ticks as every run has them
    total_ticks = base.ticks
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or tmp

        def runs_of(seed: int, pre_dir: str | None) -> list:
            return [(seed, stack, ticks, pre_dir, late, root, stack) for stack in STACKS]

        pre_jobs, ready = ([(s, pretrain, root) for s in seeds_], []) if pretrain else \
            ([], [j for s in seeds_ for j in runs_of(s, None)])
        # with no pretraining the learned3 runs are the scratch runs already (same seed)
        scratch_jobs = [(s, "learned3", ticks, None, late, root, SCRATCH) for s in seeds_] if scratch and pretrain else []
        total = len(pre_jobs) + len(seeds_) * len(STACKS) + len(scratch_jobs)
        _, results = run_jobs(pre_jobs, ready, scratch_jobs, runs_of, min(workers, total), t0, total,
                              run=_rooms, describe=_describe, bench="rooms")
    by = {(r["seed"], r["stack"]): r for r in results}
    runs = []
    for s in seeds_:
        fig = {n: by[(s, n)] for n in STACKS}
        rate = {n: f["food_per_1000"] for n, f in fig.items()}
        s3 = rate["scripted3"]
        run = {"seed": s, **{n: {k: v for k, v in f.items() if k not in ("seed", "stack")} for n, f in fig.items()},
               "ticks_to_90": rolling_first(fig["learned3"]["eaten_ticks"], 0, total_ticks, window, 0.9 * s3),
               "learned3_vs_scripted3": _ratio(rate["learned3"], s3),
               "learned3_vs_scripted2": _ratio(rate["learned3"], rate["scripted2"]),
               "learned_global_vs_scripted3": _ratio(rate["learned_global"], s3)}
        if scratch:
            sc = by[(s, SCRATCH)] if pretrain else fig["learned3"]
            run[SCRATCH] = {**{k: v for k, v in sc.items() if k not in ("seed", "stack")},
                            "ticks_to_half": rolling_first(sc["eaten_ticks"], 0, total_ticks, window, 0.5 * s3),
                            "ratio": _ratio(sc["food_per_1000"], s3)}
        runs.append(run)
    med = lambda key: _med([r[key] for r in runs])  # noqa: E731
    out = {"benchmark": "rooms",
           **{f"{n}_food_per_1000": _med([r[n]["food_per_1000"] for r in runs]) for n in STACKS},
           "stuck_share_scripted2": _med([r["scripted2"]["stuck_share"] for r in runs]),
           "stuck_share": {n: _med([r[n]["stuck_share"] for r in runs]) for n in STACKS},
           "ticks_to_90": median_ticks([r["ticks_to_90"] for r in runs]),
           SCRATCH: ({"learned3_food_per_1000": _med([r[SCRATCH]["food_per_1000"] for r in runs]),
                      "ticks_to_half": median_ticks([r[SCRATCH]["ticks_to_half"] for r in runs]),
                      "ratio": _med([r[SCRATCH]["ratio"] for r in runs]),
                      "from_the_learned3_runs": not pretrain} if scratch else None),
           "learned3_vs_scripted3": med("learned3_vs_scripted3"),
           "learned3_vs_scripted2": med("learned3_vs_scripted2"),
           "learned_global_vs_scripted3": med("learned_global_vs_scripted3"),
           "decisions": {n: _shares_median([r[n]["decisions"]["global"] for r in runs]) for n in THREE},
           "runs": runs, "seeds": seeds_, "pretrain_ticks": pretrain, "ticks": total_ticks,
           "late_fraction": late, "window": window}
    if plot is not None:
        eaten = {n: [r[n]["eaten_ticks"] for r in runs] for n in STACKS}
        if scratch:
            eaten[SCRATCH] = [r[SCRATCH]["eaten_ticks"] for r in runs]
        plot_rooms(out, eaten, total_ticks, Path(plot), plot_window(total_ticks, plot_window_ticks))
        out["plot"] = str(plot)
    out["workers"] = workers
    out["elapsed_s"] = round(time.monotonic() - t0, 1)
    return out


# ---------------------------------------------------------------- the figure

def plot_rooms(result: dict, eaten: dict[str, list[list[int]]], ticks: int, path: Path, window: int) -> None:
    """The bench's figure into ``path`` (PNG): (a) meals per 1,000 ticks over the run
    (trailing ``window`` ticks) per stack (``eaten``: per stack, per seed, the ticks of
    its meals), the median over seeds thick and each seed thin, the late ticks shaded;
    (b) the global level's command shares over the late ticks for the stacks of
    :data:`THREE` (``result["runs"][i][stack]["decisions"]["global"]``; bars: the
    median over seeds, whiskers: their range)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from deploy.reports.forage import draw_meal_rate

    seeds, runs, late = result["seeds"], result["runs"], result["late_fraction"]
    many = len(seeds) > 1
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 4.8), gridspec_kw={"width_ratios": [2, 1]})
    draw_meal_rate(ax, eaten, [("intact", 0, ticks)], window)
    ax.axvspan(int(ticks * (1 - late)), ticks, color="0.5", alpha=0.08, lw=0)
    ax.set_title("meals per 1,000 ticks" + (f", {len(seeds)} seeds (thick: their median, thin: each seed)"
                                            if many else "") + f"; shaded: the last {late:.0%}", fontsize=10)
    names = None
    stacks = [n for n in THREE if any((r.get(n) or {}).get("decisions", {}).get("global") for r in runs)]
    width = 0.8 / max(1, len(stacks))
    for i, n in enumerate(stacks):
        shares = [r[n]["decisions"]["global"] for r in runs if r[n]["decisions"]["global"]]
        names = names or list(shares[0])
        a = np.array([[np.nan if s.get(c) is None else s[c] for c in names] for s in shares], dtype=float)
        if not np.isfinite(a).any():
            continue
        x = np.arange(len(names))
        medv = np.nanmedian(a, axis=0)
        err, top = None, medv
        if len(a) > 1:
            top = np.nanmax(a, axis=0)
            err = np.vstack([medv - np.nanmin(a, axis=0), top - medv])
        pos = x - 0.4 + width * (i + 0.5)
        bx.bar(pos, medv, width, yerr=err, capsize=2, color=f"C{list(STACKS).index(n)}", label=n)
        for px, v, y in zip(pos, medv, top):
            if np.isfinite(v):
                bx.text(px, y + 0.01, f"{v:.2f}", ha="center", va="bottom", fontsize=6.5)
    if names:
        bx.set_xticks(np.arange(len(names)), [c.replace("seek_", "") for c in names])
        bx.legend(fontsize=8, title="stack", title_fontsize=8)
    bx.set_ylim(0, 1.1)
    bx.set_ylabel("share of the late ticks" + ("\n(bars: median over seeds, whiskers: their range)" if many else ""))
    bx.grid(alpha=0.3, axis="y")
    bx.set_title(f"global level: local navigation's command in force,\nlast {late:.0%} of the run", fontsize=9)
    fig.suptitle(f"dacs bench rooms: seed{f's {seeds[0]}-{seeds[-1]}' if many else f' {seeds[0]}'}, "
                 f"gaits pretrained {result['pretrain_ticks']} ticks", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "rooms", "global navigation in rooms: learned and hand-written stacks of levels",
                   lambda a: bench_rooms(seeds=a.seeds, first_seed=a.first_seed, ticks=a.ticks, pretrain=a.pretrain,
                                         late=a.late, window=a.window, workers=a.workers, keep=a.keep,
                                         scratch=not a.skip_scratch, plot=a.plot, plot_window_ticks=a.plot_window))
    sp.add_argument("--seeds", type=int, default=3, help="number of seeds")
    sp.add_argument("--first-seed", type=int, default=1, help="seeds first-seed .. first-seed+seeds-1")
    sp.add_argument("--ticks", type=int, default=None, help="ticks per run (default: deploy/rooms.toml's)")
    sp.add_argument("--pretrain", type=int, default=8000,
                    help="ticks of gait training (paper.toml's intact phase) before the rooms (0: none)")
    sp.add_argument("--workers", type=int, default=None,
                    help="processes running the runs of all seeds (default: the CPU count)")
    sp.add_argument("--late", type=float, default=0.25,
                    help="the last fraction of each run the late figures are measured over (default 0.25)")
    sp.add_argument("--window", type=int, default=4000,
                    help="ticks of the rolling food rate of ticks_to_90 and ticks_to_half (default 4000)")
    sp.add_argument("--skip-scratch", action="store_true",
                    help="no run of learned3 with every level learning from scratch")
    sp.add_argument("--plot", default=None, metavar="FILE.png",
                    help="draw the meal rates over time and the global level's command shares into FILE.png")
    sp.add_argument("--keep", default=None, metavar="DIR",
                    help="keep every run's folder (traces, checkpoints) in DIR")
    sp.add_argument("--plot-window", type=int, default=PLOT_WINDOW, metavar="TICKS",
                    help=f"the trailing window of --plot's meal rates (default {PLOT_WINDOW}; "
                         "at most a quarter of the run)")

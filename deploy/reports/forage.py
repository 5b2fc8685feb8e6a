"""The report of a foraging run (``[report] kind = "forage"``, ``deploy/forage.toml``).

* ``path_<phase>.png``: the robot's path over the landscape seen from above,
  early in the phase against late, with the food it ate and its falls marked;
* ``navigation_cost.png``: the navigation level's cost per navigation step
  (one step: from one meal to the next; the sum of its -r_t), like Fig. 6;
* the learned navigation policy as a table (state -> command) at the end of
  each phase, from the phase checkpoints;
* ``meals.png``: meals per 1,000 ticks over the run (a trailing window of 2,000
  ticks, at most a quarter of the run), the phases' starts and faults marked;
* ``commands.png`` and a table: the share of the ticks each locomotion command
  was in force (the navigator's ``action``), per phase, over its last quarter
  (the table also over the whole phase);
* ``summary.json`` and ``report.md``: per phase food eaten, falls and
  wall-contact ticks per 1,000 ticks, over the phase and over its last quarter,
  the command shares and the stuck episodes (more than 1,000 ticks without a
  meal within 0.5 m: :func:`deploy.reports.forage_measures.stuck_stretches`).

It reads the top level's trace (the hunger drive: meals, falls, position) and
the navigation level's (its r_t, wall contact); the levels are found by place:
the top of the robot's stack and the level below it.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from deploy.reports.analysis import read_trace  # noqa: E402
from deploy.reports.forage_measures import COMMANDS, PLOT_WINDOW, command_shares, plot_window, rolling_rate, stuck_episodes  # noqa: E402
from deploy.reports.plugin import Report  # noqa: E402

EARLY = 2000  # ticks of a phase shown as "early" and as "late"
NAV_COLOURS = {"learned": "tab:blue", "navigation": "tab:blue", "scripted": "tab:orange",
               "navigation_steer": "tab:orange", "random": "0.45", "navigation_random": "0.45"}
PHASE_COLOURS = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:olive")


def _rect(ax, center, size, yaw_deg, **kw) -> None:
    (cx, cy), (w, h) = center, size
    t = math.radians(yaw_deg)
    c, s = math.cos(t), math.sin(t)
    corners = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in
               ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2))]
    ax.add_patch(mpatches.Polygon(corners, closed=True, **kw))


def draw_world(ax, spec) -> None:
    """Walls, the mesa, ramps, substances and the food's first places, from above."""
    for s in spec.substances:
        _rect(ax, s.center, s.size, s.yaw_deg, color=s.colour, alpha=0.35, lw=0)
        ax.text(*s.center, s.name, ha="center", va="center", fontsize=7, color="0.3")
    for p in tuple(spec.cliffs) + tuple(spec.plateaus):
        _rect(ax, p.center, p.size, p.yaw_deg, facecolor="tan", edgecolor="saddlebrown", lw=1.5, alpha=0.6)
    for r in spec.ramps:
        _rect(ax, r.center, (r.length, r.width), r.yaw_deg, facecolor="wheat", edgecolor="0.5", lw=0.8, alpha=0.6)
    for w in spec.walls:
        _rect(ax, w.center, (w.length, max(w.thickness, 0.04)), w.yaw_deg, color="0.2")
    if spec.food is not None:
        for i, (x, y) in enumerate(spec.food.items):
            ax.add_patch(mpatches.Circle((x, y), spec.food.radius, fill=False, ec="green", lw=1, ls="--",
                                         label="food at the start (it comes back elsewhere)" if i == 0 else None))
    ax.set_aspect("equal")


def _number(v: str):
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def read_rows(path: Path) -> list[dict]:
    """A trace with its numbers as numbers (flags read 0 / 1; an empty cell stays '')."""
    return [{k: _number(v) for k, v in r.items()} for r in read_trace(path)]


def phase_spans(dep) -> list[tuple[str, int, int]]:
    out, start = [], 0
    for p in dep.phases:
        out.append((p.name, start, start + p.ticks))
        start += p.ticks
    return out


def plot_paths(dep, spec, top: list[dict], out: Path) -> list[str]:
    files = []
    for name, lo, hi in phase_spans(dep):
        fig, axes = plt.subplots(1, 2, figsize=(10, 5), sharex=True, sharey=True)
        for ax, (label, a, b) in zip(axes, (("early", lo, min(hi, lo + EARLY)), ("late", max(lo, hi - EARLY), hi))):
            draw_world(ax, spec)
            rows = [r for r in top if a <= r["tick"] < b]
            ax.plot([r["x"] for r in rows], [r["y"] for r in rows], lw=0.7, color="tab:blue")
            meals = [r for r in rows if r["performed"]]
            ax.plot([r["x"] for r in meals], [r["y"] for r in meals], "o", color="green", ms=6, label="ate")
            falls = [r for prev, r in zip(rows, rows[1:]) if r["falls_total"] > prev["falls_total"]]
            ax.plot([r["x"] for r in falls], [r["y"] for r in falls], "x", color="red", ms=8, mew=2, label="fell")
            ax.set_title(f"{label}: ticks {a}-{b}, {len(meals)} meals, {len(falls)} falls")
            ax.grid(alpha=0.2)
        axes[0].legend(loc="lower right", fontsize=7)
        fig.suptitle(f"phase '{name}', seed {dep.seed}: the path from above")
        fig.tight_layout()
        f = f"path_{name}.png"
        fig.savefig(out / f, dpi=100)
        plt.close(fig)
        files.append(f)
    return files


def navigation_steps(nav: list[dict]) -> list[dict]:
    """One step per meal: its tick and its cost, the sum of -r_t since the last meal."""
    steps, acc, n = [], 0.0, 0
    for r in nav:
        if r.get("judged", -1) == -1:
            continue
        acc -= r["r_t"]
        n += 1
        if r["performed"]:
            steps.append({"tick": r["tick"], "phase": r["phase"], "cost": acc, "ticks": n})
            acc, n = 0.0, 0
    return steps


def plot_cost(dep, steps: list[dict], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, (name, lo, hi) in enumerate(phase_spans(dep)):
        mine = [s for s in steps if s["phase"] == i]
        ax.plot([s["tick"] for s in mine], [s["cost"] for s in mine], ".", ms=4, label=f"{name}", alpha=0.6)
        if len(mine) >= 5:
            k = 5
            avg = [sum(s["cost"] for s in mine[j - k:j]) / k for j in range(k, len(mine) + 1)]
            ax.plot([s["tick"] for s in mine[k - 1:]], avg, lw=1.5)
        if i:
            ax.axvline(lo, color="0.4", ls="--", lw=1)
    ax.set_xlabel("tick")
    ax.set_ylabel("cost per navigation step (meal to meal)")
    ax.set_yscale("log")
    ax.set_title(f"navigation cost per step, seed {dep.seed} (dots: steps; lines: mean of 5)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "navigation_cost.png", dpi=100)
    plt.close(fig)
    return "navigation_cost.png"


def fault_note(phase) -> str:
    """What a phase's faults do, for a figure: e.g. "leg0 h, leg1 v off"; "actuators
    restored" for faults that only enable; "" for none."""
    off = [f"leg{f['leg']} {f['direction']}" for f in phase.faults if f.get("disabled", True)]
    return f"{', '.join(off)} off" if off else ("actuators restored" if phase.faults else "")


def draw_meal_rate(ax, eaten: dict[str, list[list[int]]], phases: list[tuple[str, int, int]], window: int,
                   notes: dict[str, str] | None = None) -> None:
    """Meals per 1,000 ticks over a trailing ``window`` per navigator: ``eaten`` maps a
    navigator to its runs' meal ticks (one list per seed): with several seeds each
    seed's thin and their median thick. ``phases``: ``(name, start, ticks)``, their
    starts drawn as dashed lines and named (with ``notes[name]``)."""
    import numpy as np

    end = phases[-1][1] + phases[-1][2]
    step = max(1, window // 20)
    top = 0.0
    for i, (name, runs) in enumerate(eaten.items()):
        colour = NAV_COLOURS.get(name, f"C{i}")
        curves = [rolling_rate(ev, 0, end, window, step) for ev in runs]
        if not curves or not curves[0][0]:
            continue
        x, ys = curves[0][0], np.array([c[1] for c in curves])
        if len(runs) > 1:
            for y in ys:
                ax.plot(x, y, color=colour, lw=0.6, alpha=0.35)
        med = np.median(ys, axis=0)
        ax.plot(x, med, color=colour, lw=2, label=name + (" (median)" if len(runs) > 1 else ""))
        top = max(top, float(ys.max()))
    for name, start, _ in phases:
        if start:
            ax.axvline(start, color="0.3", ls="--", lw=1)
        note = (notes or {}).get(name)
        right = start > 0.85 * end   # a phase near the end: its name left of its line
        text = f"{name}" + (f":\n{note}" if note else "")
        ax.text(start, 0.97, f"{text} " if right else f" {text}", transform=ax.get_xaxis_transform(),
                va="top", ha="right" if right else "left", fontsize=8, color="0.2")
    ax.set_xlim(0, end)
    ax.set_ylim(0, max(1.0, top) * 1.35)   # room for the phases' names above the curves
    ax.set_xlabel("tick")
    ax.set_ylabel(f"meals per 1,000 ticks\n(trailing window of {window} ticks)")
    ax.grid(alpha=0.3)
    if any(line.get_label()[:1] != "_" for line in ax.get_lines()):
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, ncol=3, frameon=False)


def draw_command_shares(ax, shares: dict[str, list[dict]], lost: str | None = None,
                        commands: tuple[str, ...] = COMMANDS, title: str = "phase",
                        colours: tuple[str, ...] = PHASE_COLOURS) -> None:
    """Grouped bars: per command (``commands``, the locomotion commands unless told),
    its share of the ticks per phase (``shares``: phase -> one ``{command: share}`` per
    seed; bars the median, with several seeds whiskers to the seeds' least and most);
    ``lost``: the command the severe fault removes, named under its group; ``title``:
    the legend's, what the keys of ``shares`` are; ``colours``: of their bars."""
    import numpy as np

    n = max(1, len(shares))
    width = 0.8 / n
    x = np.arange(len(commands))
    for i, (name, runs) in enumerate(shares.items()):
        a = np.array([[np.nan if (s or {}).get(c) is None else s[c] for c in commands] for s in runs], dtype=float)
        if not len(a) or not np.isfinite(a).any():
            continue
        med = np.nanmedian(a, axis=0)
        pos = x - 0.4 + width * (i + 0.5)
        err, top = None, med
        if len(a) > 1:
            top = np.nanmax(a, axis=0)
            err = np.vstack([med - np.nanmin(a, axis=0), top - med])
        ax.bar(pos, med, width, yerr=err, capsize=2, color=colours[i % len(colours)], label=name)
        for px, v, y in zip(pos, med, top):
            if np.isfinite(v):
                ax.text(px, y + 0.01, f"{v:.2f}", ha="center", va="bottom", fontsize=6.5 if n > 2 else 7)
    ax.set_xticks(x, [c + ("\n(lost)" if c == lost else "") for c in commands])
    for lab, c in zip(ax.get_xticklabels(), commands):
        if c == lost:
            lab.set_fontweight("bold")
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("share of the ticks")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, title=title, title_fontsize=8)


def plot_meals(dep, label: str, eaten: list[int], out: Path) -> str:
    spans = [(name, lo, hi - lo) for name, lo, hi in phase_spans(dep)]
    window = plot_window(dep.ticks, PLOT_WINDOW)
    fig, ax = plt.subplots(figsize=(9, 4))
    draw_meal_rate(ax, {label: [eaten]}, spans, window, notes={p.name: fault_note(p) for p in dep.phases})
    ax.set_title(f"meals per 1,000 ticks, seed {dep.seed}, navigator {label}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "meals.png", dpi=100)
    plt.close(fig)
    return "meals.png"


def plot_commands(dep, label: str, shares: dict[str, dict], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 3.8))
    draw_command_shares(ax, {name: [s] for name, s in shares.items()})
    ax.set_title(f"navigator {label}: commands in force, last quarter of each phase", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "commands.png", dpi=100)
    plt.close(fig)
    return "commands.png"


def shares_table(phases: dict) -> list[str]:
    """The command shares per phase (whole phase and last quarter) as a Markdown table."""
    lines = ["| phase | ticks counted | " + " | ".join(COMMANDS) + " |", "|---|---|" + "---|" * len(COMMANDS)]
    for name, p in phases.items():
        for what, key in (("whole", "command_shares"), ("last quarter", "late_command_shares")):
            s = p[key]
            lines.append(f"| {name} | {what} | "
                         + " | ".join("-" if s[c] is None else f"{s[c]:.3f}" for c in COMMANDS) + " |")
    return lines


def policy_table(dep, robot, level, ckpt: Path) -> list[str]:
    """The navigation level's greedy command per visited state, from a checkpoint."""
    from dacs_bus.checkpoint import load_checkpoint
    from dacs_bus.plugin import build_plugin

    if not ckpt.is_file():
        return [f"(no checkpoint {ckpt.name})"]
    plugin = build_plugin(level.plugin, level.params, dep.level_seed(robot.name, level))
    if not plugin.adaptive:
        return [f"(level {level.name} is not adaptive: plugin {level.plugin})"]
    state, _ = load_checkpoint(ckpt)
    plugin.load_state_dict(state["plugin"])
    rows = plugin.policy({})["policy"][plugin.commands[0]]
    rows.sort(key=lambda r: -r["visits"])
    lines = ["| state (sector, far, wall, cliff, stalled) | greedy | value | visits |", "|---|---|---|---|"]
    for r in rows[:24]:
        lines.append(f"| {tuple(r['state'])} | {plugin.actions[r['greedy']]} | {r['value']:.1f} | {r['visits']} |")
    if len(rows) > 24:
        lines.append(f"| ... {len(rows) - 24} more states | | | |")
    return lines


class ForageReport(Report):
    """Paths, the navigation cost per step, the policy tables, the per-phase rates."""

    def build(self, dep, out: Path, wall_s: float | None = None) -> dict:
        from world import load_world_file

        out = Path(out)
        robot = dep.robots[0]
        top, nav_level = robot.levels[-1], robot.levels[-2]
        spec = load_world_file(dep.world_file)
        trace = out / "trace"
        top_rows = read_rows(trace / f"{robot.name}.{top.name}.csv")
        nav_rows = read_rows(trace / f"{robot.name}.{nav_level.name}.csv")
        actions = {r["tick"]: r.get("action") for r in nav_rows}
        eaten = [r["tick"] for r in top_rows if r["performed"]]
        where = {r["tick"]: (r["x"], r["y"]) for r in top_rows if r.get("x", "") != "" and r.get("y", "") != ""}
        phases = {}
        for i, (name, lo, hi) in enumerate(phase_spans(dep)):
            rows = [r for r in top_rows if lo <= r["tick"] < hi]
            late = [r for r in rows if r["tick"] >= hi - (hi - lo) // 4]
            walls = {r["tick"] for r in nav_rows if lo <= r["tick"] < hi and r.get("wall")}
            falls = sum(1 for a, b in zip(rows, rows[1:]) if b["falls_total"] > a["falls_total"])
            per = lambda n, k: round(1000.0 * n / max(1, k), 3)  # noqa: E731
            phases[name] = {"ticks": hi - lo, "food": sum(r["performed"] for r in rows),
                            "food_per_1000": per(sum(r["performed"] for r in rows), len(rows)),
                            "late_food_per_1000": per(sum(r["performed"] for r in late), len(late)),
                            "falls_per_1000": per(falls, len(rows)), "wall_ticks_per_1000": per(len(walls), len(rows)),
                            "command_shares": command_shares(actions, lo, hi),
                            "late_command_shares": command_shares(actions, hi - (hi - lo) // 4, hi),
                            "stuck_episodes": stuck_episodes(eaten, where, lo, hi)}
        steps = navigation_steps(nav_rows) if nav_level.plugin == "navigation" else []
        figures = plot_paths(dep, spec, top_rows, out)
        if steps:
            figures.append(plot_cost(dep, steps, out))
        figures.append(plot_meals(dep, nav_level.plugin, eaten, out))
        figures.append(plot_commands(dep, nav_level.plugin, {n: p["late_command_shares"] for n, p in phases.items()},
                                     out))
        summary = {"deployment": dep.name, "seed": dep.seed, "ticks": dep.ticks, "wall_s": wall_s,
                   "navigator": nav_level.plugin, "phases": phases}
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        md = [f"# {dep.name}: seed {dep.seed}, {dep.ticks} ticks, navigator `{nav_level.plugin}`", ""]
        md += ["| phase | meals | per 1,000 ticks | last quarter, per 1,000 | falls per 1,000 | "
               "wall-contact ticks per 1,000 | stuck episodes |", "|---|---|---|---|---|---|---|"]
        for name, p in phases.items():
            md.append(f"| {name} | {p['food']} | {p['food_per_1000']} | {p['late_food_per_1000']} | "
                      f"{p['falls_per_1000']} | {p['wall_ticks_per_1000']} | {p['stuck_episodes']} |")
        md += ["", "(a stuck episode: more than 1,000 ticks without a meal in which the body stayed within 0.5 m "
               "of where it began)"]
        md += ["", f"Commands the navigator (`{nav_level.plugin}`) had in force, share of the ticks:", ""]
        md += shares_table(phases)
        md.append("")
        md += [f"![{f}]({f})" for f in figures]
        ck = out / "checkpoints"
        for i, (name, _, _) in enumerate(phase_spans(dep)):
            last = i == len(dep.phases) - 1
            path = ck / f"{robot.name}.{nav_level.name}{'' if last else f'.phase{i}'}.ckpt"
            md += ["", f"## The navigation policy at the end of phase '{name}'", ""]
            md += policy_table(dep, robot, nav_level, path)
        md += ["", "## Reading", "", reading(phases)]
        (out / "report.md").write_text("\n".join(md) + "\n")
        return summary


def reading(phases: dict) -> str:
    names = list(phases)
    if len(names) < 2:
        p = phases[names[0]]
        return f"The robot ate {p['food']} times ({p['late_food_per_1000']} per 1,000 ticks late in the run)."
    a, b = phases[names[0]], phases[names[1]]
    ratio = b["late_food_per_1000"] / a["late_food_per_1000"] if a["late_food_per_1000"] else float("nan")
    return (f"Late in '{names[0]}' the robot ate {a['late_food_per_1000']} times per 1,000 ticks; late in "
            f"'{names[1]}' {b['late_food_per_1000']} ({ratio:.2f} of it). One seed: the spread over seeds is in "
            f"`dacs bench forage`.")

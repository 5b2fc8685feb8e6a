"""The report of a foraging run (``[report] kind = "forage"``, ``deploy/forage.toml``).

* ``path_<phase>.png``: the robot's path over the landscape seen from above,
  early in the phase against late, with the food it ate and its falls marked;
* ``navigation_cost.png``: the navigation level's cost per navigation step
  (one step: from one meal to the next; the sum of its -r_t), like Fig. 6;
* the learned navigation policy as a table (state -> command) at the end of
  each phase, from the phase checkpoints;
* ``summary.json`` and ``report.md``: per phase food eaten, falls and
  wall-contact ticks per 1,000 ticks, over the phase and over its last quarter.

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

from .analysis import read_trace  # noqa: E402
from .reporting import Report  # noqa: E402

EARLY = 2000  # ticks of a phase shown as "early" and as "late"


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


def policy_table(dep, robot, level, ckpt: Path) -> list[str]:
    """The navigation level's greedy command per visited state, from a checkpoint."""
    from dacs_bus.checkpoint import load_checkpoint
    from dacs_bus.plugin import load_plugin_class

    if not ckpt.is_file():
        return [f"(no checkpoint {ckpt.name})"]
    plugin = load_plugin_class(level.plugin)(level.params, dep.level_seed(robot.name, level))
    if not plugin.adaptive:
        return [f"(level {level.name} is not adaptive: plugin {level.plugin})"]
    state, _ = load_checkpoint(ckpt)
    plugin.load_state_dict(state["plugin"])
    rows = plugin.policy({})["policy"][plugin.commands[0]]
    rows.sort(key=lambda r: -r["visits"])
    lines = ["| state (sector, near, wall, cliff, substance, stalled) | greedy | value | visits |", "|---|---|---|---|"]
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
                            "falls_per_1000": per(falls, len(rows)), "wall_ticks_per_1000": per(len(walls), len(rows))}
        steps = navigation_steps(nav_rows) if nav_level.plugin == "navigation" else []
        figures = plot_paths(dep, spec, top_rows, out)
        if steps:
            figures.append(plot_cost(dep, steps, out))
        summary = {"deployment": dep.name, "seed": dep.seed, "ticks": dep.ticks, "wall_s": wall_s,
                   "navigator": nav_level.plugin, "phases": phases}
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        md = [f"# {dep.name}: seed {dep.seed}, {dep.ticks} ticks, navigator `{nav_level.plugin}`", ""]
        md += ["| phase | meals | per 1,000 ticks | last quarter, per 1,000 | falls per 1,000 | wall-contact ticks per 1,000 |",
               "|---|---|---|---|---|---|"]
        for name, p in phases.items():
            md.append(f"| {name} | {p['food']} | {p['food_per_1000']} | {p['late_food_per_1000']} | "
                      f"{p['falls_per_1000']} | {p['wall_ticks_per_1000']} |")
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

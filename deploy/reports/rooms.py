"""The report of a run in a world of rooms (``[report] kind = "rooms"``, ``deploy/rooms.toml``).

* ``paths.png``: the robot's path from above with the walls, the rooms (named)
  and the doorways (numbered, each in the colour of the command that seeks it),
  the path coloured by the navigation command in force (``seek_food`` or
  ``seek_door_k``: what the global level sent), meals and falls marked; one
  panel per phase, or per quarter of a one-phase run (early against late);
* ``meals.png``: meals per 1,000 ticks over the run
  (:func:`deploy.reports.forage.plot_meals`);
* ``global_commands.png`` and a table: the global level's share of the ticks per
  navigation command it sent (its ``action``), over the run's first quarter and
  the last quarter (of each phase); with the learned global level also its
  greedy choice per (room, food's room) at the end of the run beside the
  shortest-path rule's;
* ``navigation_modes.png`` and a table: per navigation command in force (the
  navigation trace's ``command``), the share of the ticks navigation sent each
  locomotion mode (its ``action``), first quarter against last;
* ``summary.json`` and ``report.md``: food per 1,000 ticks (whole run, first and
  last quarter, per phase), falls and wall-contact ticks per 1,000, the shares
  above, the room visits (share of the ticks per room) and the doorway crossings
  (:func:`doorway_crossings`).

The levels are found by name, else by place: ``navigation`` (else the one above
the bottom), ``global`` (else the one between navigation and the top, in a stack
of four or more; none in a 2-level stack over locomotion: its parts are left
out), the top (the hunger drive: meals, falls, the body's x, y). Without a
global level the rooms come from the body's position (``WorldSpec.room_at``).
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from deploy.reports.forage import draw_command_shares, draw_world, phase_spans, plot_meals, read_rows  # noqa: E402
from deploy.reports.forage_measures import COMMANDS as MODES, command_shares  # noqa: E402
from deploy.reports.plugin import Report  # noqa: E402
from services.levels.rooms import COMMANDS  # noqa: E402

#: the colour of each navigation command (COMMANDS' order): of the path under it and of doorway k
COMMAND_COLOURS = ("tab:green", "tab:blue", "tab:orange", "tab:red", "tab:purple")
MODE_COLOURS = ("tab:cyan", "0.6", "tab:olive", "tab:brown")  # forward, backward, left, right: not the commands


def window_greys(n: int) -> tuple[str, ...]:
    """Bar colours of ``n`` windows of ticks in time order: light (early) to dark (late)."""
    return tuple(str(round(0.75 - 0.55 * i / max(1, n - 1), 2)) for i in range(n))
JUMP_M = 0.5  # a move longer than this in one tick is a reset (after a fall): the path is not drawn across it


def _cell(v):
    return None if v in (None, "") else v


def modes_per_command(nav: list[dict], lo: int, hi: int) -> dict:
    """Per navigation command in force (``command``), how many ticks of [lo, hi) it was
    in force and the share of them navigation sent each locomotion mode (``action``)."""
    out = {}
    for k, c in enumerate(COMMANDS):
        pairs = [(r["tick"], r.get("action")) for r in nav if _cell(r.get("command")) == k]
        ticks = sum(1 for t, a in pairs if lo <= t < hi and _cell(a) is not None)
        out[c] = {"ticks": ticks, "shares": command_shares(pairs, lo, hi, MODES)}
    return out


def room_series(glob: list[dict] | None, top: list[dict], spec) -> tuple[list[tuple[int, int]], str]:
    """(tick, room) per tick, and where they come from: the global trace's ``room``
    if there is one, else the body's position in the top trace."""
    if glob is not None and glob and "room" in glob[0]:
        return [(r["tick"], int(r["room"])) for r in glob if _cell(r.get("room")) is not None], "global"
    return [(r["tick"], spec.room_at(float(r["x"]), float(r["y"]))) for r in top
            if _cell(r.get("x")) is not None and _cell(r.get("y")) is not None], "position"


def doorway_crossings(rooms: Sequence[tuple[int, int]], doors: Sequence[tuple[int, int]],
                      lo: int = 0, hi: int | None = None) -> tuple[list[int], int]:
    """Crossings per doorway in the (tick, room) series ``rooms``: a change of room
    between two successive rows whose pair of rooms is doorway k's counts for k, in the
    span [lo, hi) that holds the tick it arrives at (so spans side by side share out a
    run's crossings); the count of other changes (rooms no doorway joins: a reset, a
    room of -1) is returned beside."""
    per, other = [0] * len(doors), 0
    pairs = [frozenset(ab) for ab in doors]
    for (t0, a), (t1, b) in zip(rooms, rooms[1:]):
        if a == b or not (lo <= t1 and (hi is None or t1 < hi)):
            continue
        k = next((i for i, p in enumerate(pairs) if p == {a, b}), None)
        if k is None:
            other += 1
        else:
            per[k] += 1
    return per, other


def room_visits(rooms: Sequence[tuple[int, int]], names: Sequence[str]) -> dict:
    """The share of the ticks per room (by name; "none" for ticks in no room, if any)."""
    counts = {n: 0 for n in names}
    for _, r in rooms:
        key = names[r] if 0 <= r < len(names) else "none"
        counts[key] = counts.get(key, 0) + 1
    n = sum(counts.values())
    return {k: round(v / n, 4) if n else None for k, v in counts.items()}


def find_levels(robot):
    """(navigation, global or None, top) of the robot's stack: by name, else by place."""
    levels = robot.levels
    by_name = {lv.name: lv for lv in levels}
    top = levels[-1]
    nav = by_name.get("navigation", levels[1] if len(levels) > 2 else levels[0])
    glob = by_name.get("global")
    if glob is None and len(levels) >= 4:
        glob = levels[levels.index(nav) + 1]
    return nav, (glob if glob is not top and glob is not nav else None), top


# ---------------------------------------------------------------- figures

def draw_rooms(ax, spec) -> None:
    """The world (walls, the food's first places), the rooms' names and the doorways numbered."""
    draw_world(ax, spec)
    if spec.rooms:  # each name in its room's corner farthest from the map's middle, out of the way
        mx = (min(r.region[0] for r in spec.rooms) + max(r.region[1] for r in spec.rooms)) / 2
        my = (min(r.region[2] for r in spec.rooms) + max(r.region[3] for r in spec.rooms)) / 2
    for i, room in enumerate(spec.rooms):
        x0, x1, y0, y1 = room.region
        left, low = abs(x0 - mx) >= abs(x1 - mx), abs(y0 - my) >= abs(y1 - my)
        ax.text(x0 + 0.18 if left else x1 - 0.18, y0 + 0.15 if low else y1 - 0.15, f"{room.name} (room {i})",
                ha="left" if left else "right", va="bottom" if low else "top",
                fontsize=11, color="0.45", fontweight="bold", zorder=0)
    for k, d in enumerate(spec.doorways):
        colour = COMMAND_COLOURS[1 + k] if 1 + k < len(COMMAND_COLOURS) else "0.3"
        ax.plot(*d.center, "o", ms=17, mfc="white", mec=colour, mew=2.5, zorder=5)
        ax.text(*d.center, str(k), ha="center", va="center", fontsize=10, fontweight="bold", color=colour, zorder=6)
    lim = [-3.25, 3.25]
    if spec.rooms:
        lim = [min(r.region[0] for r in spec.rooms) - 0.25, max(r.region[1] for r in spec.rooms) + 0.25]
        ylim = [min(r.region[2] for r in spec.rooms) - 0.25, max(r.region[3] for r in spec.rooms) + 0.25]
    else:
        ylim = lim
    ax.set_xlim(*lim)
    ax.set_ylim(*ylim)


def path_panels(dep) -> list[tuple[str, int, int]]:
    """(title, lo, hi) of the path's panels: one per phase, or the quarters of a one-phase run."""
    spans = phase_spans(dep)
    if len(spans) > 1:
        return [(f"phase '{n}'", lo, hi) for n, lo, hi in spans]
    name, lo, hi = spans[0]
    q = (hi - lo) / 4
    return [(f"quarter {i + 1}", lo + round(i * q), lo + round((i + 1) * q)) for i in range(4)]


def _n(k: int, what: str) -> str:
    return f"{k} {what}{'' if k == 1 else 's'}"


def plot_paths(dep, spec, top: list[dict], command_at: dict[int, int | None], rooms, out: Path) -> str:
    panels = path_panels(dep)
    one_phase = len(phase_spans(dep)) == 1
    cols = 2 if one_phase else min(3, len(panels))
    rows_n = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(5.0 * cols, 5.3 * rows_n + 1.2), squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    doors = [d.rooms for d in spec.doorways]
    for ax, (title, a, b) in zip(axes.flat, panels):
        draw_rooms(ax, spec)
        rows = [r for r in top if a <= r["tick"] < b and _cell(r.get("x")) is not None]
        segs, colours = [], []
        for p, q in zip(rows, rows[1:]):
            if q["tick"] != p["tick"] + 1 or math.hypot(q["x"] - p["x"], q["y"] - p["y"]) > JUMP_M:
                continue
            c = command_at.get(p["tick"])
            segs.append([(p["x"], p["y"]), (q["x"], q["y"])])
            colours.append(COMMAND_COLOURS[c] if c is not None and 0 <= c < len(COMMAND_COLOURS) else "0.5")
        ax.add_collection(LineCollection(segs, colors=colours, linewidths=1.1, alpha=0.85, zorder=3))
        meals = [r for r in rows if r["performed"]]
        ax.plot([r["x"] for r in meals], [r["y"] for r in meals], "*", ms=13, mfc="gold", mec="black", mew=0.8,
                zorder=7)
        falls = [q for p, q in zip(rows, rows[1:]) if q.get("falls_total", 0) > p.get("falls_total", 0)]
        ax.plot([r["x"] for r in falls], [r["y"] for r in falls], "x", color="red", ms=9, mew=2.5, zorder=7)
        if rows:
            ax.plot(rows[0]["x"], rows[0]["y"], "o", ms=7, mfc="none", mec="black", mew=1.5, zorder=8)
        crossed = sum(doorway_crossings(rooms, doors, a, b)[0])
        # how far the body got from where the panel begins (a sum of steps would count the body's sway)
        reach = max((math.hypot(r["x"] - rows[0]["x"], r["y"] - rows[0]["y"]) for r in rows), default=0.0)
        ax.set_title(f"{title}: ticks {a}-{b}, at most {reach:.1f} m from its start\n"
                     f"{_n(len(meals), 'meal')}, {_n(crossed, 'doorway crossing')}"
                     + (f", {_n(len(falls), 'fall')}" if falls else ""), fontsize=10)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.15)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=c, lw=2.5, label=n) for c, n in zip(COMMAND_COLOURS, COMMANDS)]
    handles += [Line2D([], [], ls="", marker="*", ms=12, mfc="gold", mec="black", label="meal"),
                Line2D([], [], ls="", marker="x", color="red", ms=8, mew=2, label="fall"),
                Line2D([], [], ls="", marker="o", mfc="none", mec="black", mew=1.5, ms=6, label="start of the panel"),
                Line2D([], [], ls="", marker="o", ms=11, mfc="white", mec="0.3", mew=2,
                       label="doorway k (colour of seek_door_k)")]
    if spec.food is not None and spec.food.items:
        handles.append(Line2D([], [], ls="", marker="o", ms=11, mfc="none", mec="green", mew=1,
                              label="food at the start (it comes back elsewhere)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8.5, frameon=False,
               title="path: the navigation command in force (sent by the level above)", title_fontsize=9)
    fig.suptitle(f"{dep.name}, seed {dep.seed}: the path from above", fontsize=12)
    fig.savefig(out / "paths.png", dpi=100)
    plt.close(fig)
    return "paths.png"


def plot_global(dep, label: str, shares: dict[str, dict], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    draw_command_shares(ax, {name: [s] for name, s in shares.items()}, commands=COMMANDS, title="ticks",
                        colours=window_greys(len(shares)))
    for lab, c in zip(ax.get_xticklabels(), COMMAND_COLOURS):
        lab.set_color(c)
    ax.set_title(f"global level ({label}): navigation command sent, share of the ticks", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "global_commands.png", dpi=100)
    plt.close(fig)
    return "global_commands.png"


def plot_modes(dep, label: str, per: dict[str, dict], out: Path) -> str:
    """Stacked bars: per navigation command in force, one bar per window (``per``:
    window -> :func:`modes_per_command`), the shares of the locomotion modes."""
    import numpy as np

    windows = list(per)
    n = len(windows)
    width = 0.8 / n
    x = np.arange(len(COMMANDS))
    fig, ax = plt.subplots(figsize=(9, 4.4))
    for i, w in enumerate(windows):
        pos = x - 0.4 + width * (i + 0.5)
        bottom = np.zeros(len(COMMANDS))
        for m, (mode, colour) in enumerate(zip(MODES, MODE_COLOURS)):
            v = np.array([per[w][c]["shares"][mode] or 0.0 for c in COMMANDS])
            latest = i == n - 1   # the earlier windows paler
            ax.bar(pos, v, width * 0.92, bottom=bottom, color=colour, alpha=0.4 + 0.6 * i / max(1, n - 1),
                   edgecolor="white", lw=0.5, label=mode if latest else None)
            for px, b, h in zip(pos, bottom, v):
                if h >= 0.07:
                    ax.text(px, b + h / 2, f"{h:.2f}", ha="center", va="center", fontsize=6.5,
                            color="white" if latest else "black")
            bottom += v
        short = "first" if w == "first quarter" else "last" if w == "last quarter" else w.replace(": last quarter",
                                                                                                  "\nlast")
        for px, c in zip(pos, COMMANDS):
            ax.text(px, 1.01, f"{short}\n{per[w][c]['ticks']}", ha="center", va="bottom", fontsize=6.5,
                    color="0.25")
    ax.set_xticks(x, COMMANDS)
    for lab, c in zip(ax.get_xticklabels(), COMMAND_COLOURS):
        lab.set_color(c)
    ax.set_ylim(0, 1.16 if n < 3 else 1.22)
    ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
    ax.set_ylabel("share of the ticks under the command")
    last = "the last quarter" + (" of the phase" if n > 2 else "")
    ax.set_xlabel("navigation command in force\n(above each bar: its window, 'first': the run's first quarter, "
                  f"'last': {last}; and its ticks under the command)", fontsize=8.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, title="locomotion mode", title_fontsize=8)
    ax.set_title(f"local navigation ({label}): the locomotion mode sent per command in force", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(out / "navigation_modes.png", dpi=100)
    plt.close(fig)
    return "navigation_modes.png"


# ---------------------------------------------------------------- tables

def _f(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def global_table(shares: dict[str, dict]) -> list[str]:
    lines = ["| ticks | " + " | ".join(COMMANDS) + " |", "|---|" + "---|" * len(COMMANDS)]
    for w, s in shares.items():
        lines.append(f"| {w} | " + " | ".join(_f(s[c]) for c in COMMANDS) + " |")
    return lines


def modes_table(per: dict[str, dict]) -> list[str]:
    lines = ["| command in force | ticks | ticks under it | " + " | ".join(MODES) + " |",
             "|---|---|---|" + "---|" * len(MODES)]
    for c in COMMANDS:
        for w, p in per.items():
            s = p[c]
            lines.append(f"| {c} | {w} | {s['ticks']} | " + " | ".join(_f(s["shares"][m]) for m in MODES) + " |")
    return lines


def global_policy_table(dep, robot, level, ckpt: Path, spec) -> list[str]:
    """The global level's greedy command per (room, food's room) from its checkpoint,
    beside the shortest-path rule's (:meth:`services.levels.rooms.RoomGraph.best_doors`)."""
    from dacs_bus.checkpoint import load_checkpoint
    from dacs_bus.plugin import build_plugin
    from services.levels.rooms import RoomGraph

    if not ckpt.is_file():
        return [f"(no checkpoint {ckpt.name})"]
    plugin = build_plugin(level.plugin, level.params, dep.level_seed(robot.name, level))
    if not plugin.adaptive:
        return [f"(level {level.name} is not adaptive: plugin {level.plugin})"]
    state, _ = load_checkpoint(ckpt)
    plugin.load_state_dict(state["plugin"])
    rows = plugin.policy({})["policy"][plugin.commands[0]]
    rows.sort(key=lambda r: tuple(r["state"]))
    names = [r.name for r in spec.rooms]
    graph = RoomGraph([d.rooms for d in spec.doorways])

    def room(i):
        return names[i] if 0 <= i < len(names) else str(i)

    def rule(here, goal):
        if here == goal:
            return "seek_food"
        best = graph.best_doors(here, goal)
        return " or ".join(COMMANDS[1 + k] for k in best) if best else "-"

    lines = ["| body in | food in | greedy | value | visits | shortest path |", "|---|---|---|---|---|---|"]
    for r in rows:
        here, goal = (int(x) for x in r["state"][:2])
        greedy = plugin.actions[r["greedy"]]
        want = rule(here, goal)
        mark = "" if greedy in want.split(" or ") else " (differs)"
        lines.append(f"| {room(here)} | {room(goal)} | {greedy}{mark} | {r['value']:.1f} | {r['visits']} | {want} |")
    return lines


# ---------------------------------------------------------------- the report

def _per(n: int, k: int) -> float:
    return round(1000.0 * n / max(1, k), 3)


class RoomsReport(Report):
    """Paths through the rooms, meal rate, each level's decisions per command, room visits, crossings."""

    def build(self, dep, out: Path, wall_s: float | None = None) -> dict:
        from world import load_world_file

        out = Path(out)
        robot = dep.robots[0]
        nav_level, glob_level, top_level = find_levels(robot)
        spec = load_world_file(dep.world_file)
        trace = out / "trace"
        top = read_rows(trace / f"{robot.name}.{top_level.name}.csv")
        nav = read_rows(trace / f"{robot.name}.{nav_level.name}.csv")
        glob = read_rows(trace / f"{robot.name}.{glob_level.name}.csv") if glob_level is not None else None

        total = dep.ticks
        q = total // 4
        first, last = ("first quarter", 0, q), ("last quarter", total - q, total)
        spans = phase_spans(dep)
        eaten = [r["tick"] for r in top if r["performed"]]
        walls = {r["tick"] for r in nav if r.get("wall")}

        def rates(lo: int, hi: int) -> dict:
            rows = [r for r in top if lo <= r["tick"] < hi]
            falls = sum(1 for a, b in zip(rows, rows[1:]) if b.get("falls_total", 0) > a.get("falls_total", 0))
            return {"ticks": hi - lo, "food": sum(r["performed"] for r in rows),
                    "food_per_1000": _per(sum(r["performed"] for r in rows), len(rows)),
                    "falls_per_1000": _per(falls, len(rows)),
                    "wall_ticks_per_1000": _per(sum(1 for t in walls if lo <= t < hi), len(rows))}

        whole, early, late = rates(0, total), rates(*first[1:]), rates(*last[1:])
        windows = [first] + ([last] if len(spans) == 1 else
                             [(f"{n}: last quarter", hi - (hi - lo) // 4, hi) for n, lo, hi in spans])
        g_actions = [(r["tick"], r.get("action")) for r in glob] if glob is not None else None
        global_shares = ({w: command_shares(g_actions, lo, hi, COMMANDS) for w, lo, hi in windows}
                         if g_actions is not None else None)
        modes = {w: modes_per_command(nav, lo, hi) for w, lo, hi in windows}
        rooms, room_source = room_series(glob, top, spec)
        names = [r.name for r in spec.rooms]
        per_door, other = doorway_crossings(rooms, [d.rooms for d in spec.doorways])
        phases = {}
        for name, lo, hi in spans:
            p = rates(lo, hi)
            p["late_food_per_1000"] = rates(hi - (hi - lo) // 4, hi)["food_per_1000"]
            phases[name] = p

        summary = {
            "deployment": dep.name, "seed": dep.seed, "ticks": total, "wall_s": wall_s,
            "levels": {"navigation": nav_level.plugin, "global": glob_level.plugin if glob_level else None,
                       "top": top_level.plugin},
            "food": whole["food"], "food_per_1000": whole["food_per_1000"],
            "first_quarter_food_per_1000": early["food_per_1000"], "late_food_per_1000": late["food_per_1000"],
            "falls_per_1000": whole["falls_per_1000"], "wall_ticks_per_1000": whole["wall_ticks_per_1000"],
            "late_wall_ticks_per_1000": late["wall_ticks_per_1000"],
            "phases": phases,
            "global_command_shares": global_shares,
            "navigation_mode_shares": modes,
            "room_source": room_source,
            "room_visits": room_visits(rooms, names),
            "doorway_crossings": [{"doorway": k, "rooms": [names[a], names[b]], "center": list(d.center),
                                   "crossings": n}
                                  for k, (d, (a, b), n) in enumerate(zip(spec.doorways,
                                                                         [d.rooms for d in spec.doorways], per_door))],
            "crossings_total": sum(per_door), "other_room_changes": other,
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

        command_at = {r["tick"]: (None if _cell(r.get("command")) is None else int(r["command"])) for r in nav}
        figures = [plot_paths(dep, spec, top, command_at, rooms, out)]
        label = nav_level.plugin if glob_level is None else f"{glob_level.plugin} over {nav_level.plugin}"
        figures.append(plot_meals(dep, label, eaten, out))
        if global_shares is not None:
            figures.append(plot_global(dep, glob_level.plugin, global_shares, out))
        figures.append(plot_modes(dep, nav_level.plugin, modes, out))

        md = [f"# {dep.name}: seed {dep.seed}, {total} ticks", "",
              "Levels: " + ", ".join(f"`{lv.name}` ({lv.plugin})" for lv in robot.levels) + ".", ""]
        md += ["| ticks | meals | per 1,000 ticks | falls per 1,000 | wall-contact ticks per 1,000 |",
               "|---|---|---|---|---|"]
        for w, r in (("whole run", whole), (first[0], early), (last[0], late)):
            md.append(f"| {w} | {r['food']} | {r['food_per_1000']} | {r['falls_per_1000']} | "
                      f"{r['wall_ticks_per_1000']} |")
        if len(spans) > 1:
            md += ["", "| phase | meals | per 1,000 ticks | last quarter, per 1,000 | falls per 1,000 | "
                   "wall-contact ticks per 1,000 |", "|---|---|---|---|---|---|"]
            for name, p in phases.items():
                md.append(f"| {name} | {p['food']} | {p['food_per_1000']} | {p['late_food_per_1000']} | "
                          f"{p['falls_per_1000']} | {p['wall_ticks_per_1000']} |")
        source = "the global trace's room" if room_source == "global" else "the body's position"
        md += ["", f"## Rooms and doorways (the rooms from {source})", "",
               "| room | share of the ticks |", "|---|---|"]
        md += [f"| {k} | {_f(v)} |" for k, v in summary["room_visits"].items()]
        md += ["", "| doorway | joins | crossings |", "|---|---|---|"]
        md += [f"| {d['doorway']} | {d['rooms'][0]}-{d['rooms'][1]} | {d['crossings']} |"
               for d in summary["doorway_crossings"]]
        md += ["", f"(a crossing: a change of room between two successive ticks through that doorway's pair of "
               f"rooms; other changes of room: {other})"]
        if global_shares is not None:
            md += ["", f"## The global level (`{glob_level.plugin}`)", "",
                   "The navigation command it sent, share of the ticks:", ""]
            md += global_table(global_shares)
            md += ["", "Its greedy choice per state at the end of the run:", ""]
            try:
                md += global_policy_table(dep, robot, glob_level, out / "checkpoints" /
                                          f"{robot.name}.{glob_level.name}.ckpt", spec)
            except Exception as e:  # a checkpoint of another shape: the report goes on without the table
                md.append(f"(no policy table: {type(e).__name__}: {e})")
        md += ["", f"## Local navigation (`{nav_level.plugin}`)", "",
               "The locomotion mode it sent per navigation command in force, share of the ticks under it:", ""]
        md += modes_table(modes)
        md += ["", "## Figures", ""]
        md += [f"![{f}]({f})" for f in figures]
        md += ["", "## Reading", "", reading(summary)]
        (out / "report.md").write_text("\n".join(md) + "\n")
        return summary


def reading(s: dict) -> str:
    out = [f"The robot ate {s['food']} times ({s['first_quarter_food_per_1000']} per 1,000 ticks in the first "
           f"quarter, {s['late_food_per_1000']} in the last), touched a wall on {s['wall_ticks_per_1000']} ticks "
           f"per 1,000 and crossed doorways {s['crossings_total']} times"]
    if s["crossings_total"]:
        d = max(s["doorway_crossings"], key=lambda d: d["crossings"])
        out.append(f" (most often doorway {d['doorway']}, {d['rooms'][0]}-{d['rooms'][1]}: {d['crossings']})")
    out.append(".")
    g = s["global_command_shares"]
    if g:
        late = g[list(g)[-1]]
        top = max((c for c in late if late[c] is not None), key=lambda c: late[c], default=None)
        if top is not None:
            out.append(f" Late in the run the global level sent {top} most ({late[top]:.2f} of the ticks).")
    out.append(" One seed: a comparison over seeds needs a bench.")
    return "".join(out)

"""The paper's figures and tables from a finished run (Figs. 6-9, Tables 1-2).

* learning curves: cost per performed step against steps/20, one curve per
  gait, per phase (Figs. 6, 7), and the whole run against ticks with the
  crippling marked;
* gait cycles: what the robot did in each gait's last period of each phase:
  the latest cycle of (state, leg commands) repeated three times with a
  performed step in each repeat (:func:`find_cycle`), from the locomotion
  trace, rendered by replaying the run's actions in a fresh world (the physics
  is deterministic; the replay checks that it meets the trace's states), drawn
  as the paper's Figs. 8, 9 do (:func:`gait_figure`: per frame the robot seen
  from above, each foot at its horizontal position, up or down, loaded or not,
  each leg's command, the failed actuator; a close rendered view under it; the
  body's cumulative motion over the cycle), and tabulated with each frame's
  r_e, r_g, r_s from the trace (Tables 1, 2). Where the trace cannot be
  replayed (rows lost when a level was killed) or the phase never commanded the
  gait: the greedy policy of the phase's checkpoint, replayed;
* report.md with the figures, the tables and the summary figures.

The report kind ``paper`` (:class:`PaperReport`, ``deploy.reports.plugin``). It reads
the bottom level's trace and checkpoints and, for the drive's verdicts and the
body's motion, the level directly above the bottom (``RobotDecl.judge``, the
gait drive), whatever its plugin's name.

With several robots (each with its own levels) every robot gets all of that in
``out/<robot>/``, and ``out`` a report.md and a summary.json over them all.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dacs_bus.checkpoint import load_checkpoint  # noqa: E402
from dacs_bus.lockstep import phase_at  # noqa: E402
from dacs_bus.plugin import build_plugin, load_plugin_class  # noqa: E402
from services.abm.actions import decode_action  # noqa: E402
from dacs_bus.readings import Readings  # noqa: E402
from services.levels.gait_drive import MODES, GaitDriveLevel  # noqa: E402
from services.levels.progress import LocomotionJudge  # noqa: E402
from services.levels.locomotion import LocomotionLevel  # noqa: E402

from deploy.reports.analysis import analyse, find_cycle, last_period, period_cycles, read_trace, steps_from_trace  # noqa: E402
from deploy.run.deployment import Deployment  # noqa: E402
from deploy.reports.plugin import Report  # noqa: E402

LEG_ACTIONS = ("hold", "v_ex", "v_rt", "h_ex", "h_rt")
COLOURS = {"forward": "tab:blue", "backward": "tab:orange", "left": "tab:green", "right": "tab:red"}


def _binned(costs: list[float], size: int = 20) -> tuple[np.ndarray, np.ndarray]:
    n = len(costs) // size
    if n == 0:
        return np.array([]), np.array([])
    a = np.asarray(costs[: n * size]).reshape(n, size).mean(axis=1)
    return np.arange(1, n + 1), a


def plot_learning(steps: list[dict], dep: Deployment, summary: dict, out: Path, robot: str | None = None) -> list[str]:
    """The learning curves into ``out``; ``robot`` named in the titles (several robots)."""
    who = f"{robot}: " if robot else ""
    files = []
    for i, p in enumerate(dep.phases):
        fig, ax = plt.subplots(figsize=(7, 4))
        for m in MODES:
            x, y = _binned([s["cost"] for s in steps if s["phase"] == i and s["command"] == m])
            if len(x):
                ax.plot(x, y, label=m, color=COLOURS[m])
        ax.set_xlabel("steps / 20")
        ax.set_ylabel("cost per step (sum of -r_t)")
        faults = ", ".join(f"leg{f['leg']} {f['direction']} off" for f in p.faults
                           if robot is None or f["robot"] == robot) or "intact"
        ax.set_title(f"{who}phase '{p.name}' ({faults}), seed {dep.seed}")
        if ax.lines:
            ax.legend()
        ax.grid(alpha=0.3)
        name = f"learning_{p.name}.png"
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(name)
    fig, ax = plt.subplots(figsize=(9, 4))
    for m in MODES:
        mine = [s for s in steps if s["command"] == m]
        if len(mine) >= 20:
            t = np.array([s["tick"] for s in mine])
            c = np.convolve([s["cost"] for s in mine], np.ones(20) / 20, mode="valid")
            ax.plot(t[19:], c, label=m, color=COLOURS[m], lw=1)
    start = 0
    for p, nxt in zip(dep.phases[:-1], dep.phases[1:]):
        start += p.ticks
        ax.axvline(start, color="k", ls="--", lw=1)
        ax.text(start, ax.get_ylim()[1] * 0.95, f" {nxt.name}", va="top")
    ax.set_xlabel("tick")
    ax.set_ylabel("cost per step (mean of 20)")
    ax.set_title(f"{who}whole run")
    if ax.get_legend_handles_labels()[0]:  # the phase lines carry no label
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))  # outside: the curves fill the axes
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "learning_run.png", dpi=110)
    plt.close(fig)
    files.append("learning_run.png")
    return files


def trace_cycles(dep: Deployment, traces: dict[str, list[dict]], wanted: dict[str, list[tuple[int, int]]],
                 show: int = 6, render: bool = True) -> dict[str, dict[tuple[int, int], tuple[int | None, list[dict]]]]:
    """Per robot and (phase, command) of ``wanted``: the cycle the robot ended that
    phase's last period of the command in, as frames {tick, action, r_e, r_g, r_s,
    dx, dyaw, image}, rendered by one replay of the run in a fresh world: every robot
    of the deployment stepped with the actions of its bottom level's trace
    (``traces``: robot -> rows, one per tick from 0), so robots that met in the run
    meet again."""
    from world import Simulation, load_world_file

    robots = {r.name: r for r in dep.robots}
    missing = [name for name in robots if name not in traces]
    if missing:
        raise RuntimeError(f"no bottom-level trace of {', '.join(missing)}")
    levels = {name: build_plugin(r.levels[0].plugin, r.levels[0].params, dep.level_seed(name, r.levels[0]))
              for name, r in robots.items()}  # their classify()
    spans, frames_at = {}, {}
    for name, keys in wanted.items():
        for phase, command in keys:
            period = last_period(traces[name], phase, command)
            found = find_cycle(period)
            p, first = found if found else (None, len(period) - min(show, len(period)))
            n = p if p else len(period) - first
            if n:
                t0 = int(period[first]["tick"])
                spans[(name, phase, command)] = p
                for k in range(n):
                    frames_at.setdefault(t0 + k, []).append((name, phase, command))
    out: dict = {name: {} for name in wanted}
    for (name, phase, command), p in spans.items():
        out[name][(phase, command)] = (p, [])
    if not frames_at:
        return out
    by_tick = {name: {int(r["tick"]): r for r in rows} for name, rows in traces.items()}
    sim = Simulation(load_world_file(dep.world_file) if dep.world_file else None, robots=tuple(robots),
                     seed=dep.seed)
    phase_ticks = [ph.ticks for ph in dep.phases]
    try:
        sense, last_phase = {name: sim.readings(name) for name in robots}, -1
        for t in range(max(frames_at) + 1):
            ph = phase_at(phase_ticks, t)
            if ph != last_phase:
                for f in dep.phases[ph].faults:
                    sim.set_fault(f["robot"], f["leg"], f["direction"], f["disabled"])
                last_phase = ph
            actions, images, before = {}, {}, {}
            for name in robots:
                row = by_tick[name].get(t)
                if row is None:
                    raise RuntimeError(f"the trace of {name} has no row for tick {t}")
                state = " ".join(str(x) for x in levels[name].classify(Readings.from_wire(sense[name])))
                if state != row["state"]:
                    raise RuntimeError(f"the replay left the trace of {name} at tick {t}: state {state} "
                                       f"against {row['state']}")
                actions[name] = [int(a) for a in row["action"].split()]
            for name, _, _ in frames_at.get(t, []):
                before[name] = sense[name]
                if render and name not in images:
                    images[name] = sim.render(name, *IMAGE_SIZE)
            sense = sim.step(actions)
            for name, phase, command in frames_at.get(t, []):
                nxt = by_tick[name].get(t + 1, {})
                out[name][(phase, command)][1].append({
                    "tick": t, "action": actions[name], "r_e": float(nxt.get("r_e", 0)),
                    "r_g": float(nxt.get("r_g", 0)), "r_s": float(nxt.get("r_s", 0)),
                    **_motion(sense[name]), **_body(before[name]), "pre_image": images.get(name)})
    finally:
        sim.close()
    return out


def replay_cycle(dep: Deployment, ckpt: Path, command: int, faults: list[dict], settle: int = 40,
                 max_cycle: int = 12, render: bool = True, lead_in: int = 40, robot: str | None = None):
    """Greedy replay of a checkpoint's policy for ``command`` (when the run's trace
    cannot be replayed, e.g. rows lost when a level was killed), the robot (default
    the first) alone in a fresh world: returns the repeating cycle as a list of
    frames {tick, action, r_e, r_g, r_s, image}."""
    from world import Simulation, load_world_file

    robot = next(r for r in dep.robots if r.name == robot) if robot else dep.robots[0]
    lv = robot.levels[0]
    level = LocomotionLevel(lv.params, dep.level_seed(robot.name, lv))
    state, _ = load_checkpoint(ckpt)
    level.load_state_dict(state["plugin"])
    judge = robot.judge  # the level above locomotion judges its steps (the gait drive)
    drive = build_plugin(judge.plugin, judge.params, 0) if judge else GaitDriveLevel({}, 0)
    progress = getattr(drive, "judge", None)
    if not isinstance(progress, LocomotionJudge) or not hasattr(drive, "order"):
        raise RuntimeError(f"level {robot.name}.{judge.name} (plugin {judge.plugin!r}) above locomotion does not "
                           f"judge gait steps on a schedule (no LocomotionJudge and order)")
    sim = Simulation(load_world_file(dep.world_file) if dep.world_file else None, robots=(robot.name,))
    try:
        for f in faults:
            if f["robot"] == robot.name:
                sim.set_fault(robot.name, f["leg"], f["direction"], f["disabled"])
        sense = sim.readings(robot.name)
        # as in the run, the gait starts where the gait before it in the drive's
        # order left the robot (from the start pose some policies just hold)
        before = drive.order[(drive.order.index(command) - 1) % len(drive.order)] if command in drive.order else None
        for _ in range(lead_in if before is not None else 0):
            s = level.classify(Readings.from_wire(sense))
            sense = sim.step({robot.name: level.output(level.abm.learner.greedy(before, s))})[robot.name]
        progress.judge.restart()
        history = []
        for t in range(settle + 3 * max_cycle):
            s = level.classify(Readings.from_wire(sense))
            legs = level.output(level.abm.learner.greedy(command, s))
            nxt = sim.step({robot.name: legs})[robot.name]
            rn = Readings.from_wire(nxt)
            r_e, r_s = level.effort(rn), level.pain(rn)
            j = progress(rn, command, command)
            ok = j.performed
            history.append({"tick": t, "state": s, "action": legs, "r_e": r_e, **_motion(nxt), **_body(sense),
                            "r_g": j.r_g, "r_s": r_s, "performed": ok,
                            "pre_image": sim.render(robot.name, *IMAGE_SIZE) if render else None})
            sense = nxt
        # the shortest period in the greedy (state, action) sequence after settling
        seq = [(h["state"], tuple(h["action"])) for h in history[settle:]]
        period = next((p for p in range(1, max_cycle + 1) if all(seq[i] == seq[i + p] for i in range(len(seq) - p))),
                      None)
        cyc = history[settle: settle + (period or 4)]
        return period, cyc
    finally:
        sim.close()


IMAGE_SIZE = (320, 140)  # the close rendered views under the schematics
LEG_COLOURS = ("#d93333", "#33a633", "#3359e6", "#e6bf1a")  # as the feet in the rendered views (world.robot)
# seen from above: h_ex moves the foot forward (to the right), v_ex puts it down, v_rt lifts it
COMMAND_TEXT = {"hold": "hold", "v_ex": "v_ex: down", "v_rt": "v_rt: lift", "h_ex": "h_ex \u2192",
                "h_rt": "\u2190 h_rt"}
LOAD_N = 0.5  # N of f_v above which a foot bears load (world.sensors.FORCE_DEADBAND_N)


def _motion(sense: dict) -> dict:
    """A frame's body motion: the transition it made (readings after the frame)."""
    m = sense["motion"]
    return {"dx": float(m[0]), "dy": float(m[1]), "dyaw": float(m[2])}


def _body(sense: dict) -> dict:
    """A frame's leg positions, foot forces and failed actuators (readings before it)."""
    return {"pos": [[float(v) for v in leg] for leg in sense["pos"]],
            "force": [[float(v) for v in leg] for leg in sense["force"]],
            "faults": [[int(leg), str(d)] for leg, d in sense.get("faults", [])],
            "belly": bool(sense.get("belly_contact", False))}


def _schematic(ax, f: dict, geometry) -> None:
    """One frame seen from above (front to the right, the robot's left up): the body,
    each leg's foot at its horizontal position along its stroke (drawn x3), big with
    a solid edge when extended (down), small and dashed when retracted (up), filled
    when it bears load; the leg's command beside it, a failed actuator in red."""
    from matplotlib.patches import FancyArrowPatch, Rectangle

    from world.robot import LEG_SIGNS

    bx, by = geometry.body_half_extents[0] * 100, geometry.body_half_extents[1] * 100
    hx, hy = geometry.hip_x * 100, geometry.hip_y * 100
    half_h, half_v = geometry.h_stroke * 50, geometry.v_stroke * 50
    k = 3.0  # horizontal stroke drawn x3
    ax.add_patch(Rectangle((-bx, -by), 2 * bx, 2 * by, facecolor="#f2f2f2", edgecolor="#555555", lw=1.2,
                           zorder=1, hatch="////" if f.get("belly") else None))
    ax.plot([bx, bx + 3, bx], [-3, 0, 3], color="#555555", lw=1.2, zorder=1)  # the nose
    faults = {(int(leg), d) for leg, d in f.get("faults", [])}
    for leg, (sx, sy) in enumerate(LEG_SIGNS):
        l_v, l_h = f["pos"][leg]
        x0, y = sx * hx, sy * hy
        x = x0 + k * 100 * l_h
        h_off, v_off = (leg, "h") in faults, (leg, "v") in faults
        ax.plot([x0 - k * half_h, x0 + k * half_h], [y, y], color="red" if h_off else "#999999",
                lw=2.5 if h_off else 1.5, ls="--" if h_off else "-", zorder=2, solid_capstyle="butt")
        ax.plot([x0], [y], marker="|", color="#777777", ms=6, zorder=2)  # the stroke centre
        down = l_v >= 0
        loaded = f["force"][leg][0] > LOAD_N
        # foot size: 3 cm retracted (up) .. 6 cm extended (down)
        size = 3.0 + 3.0 * (min(max(l_v, -half_v / 100), half_v / 100) * 100 + half_v) / (2 * half_v)
        ax.add_patch(Rectangle((x - size / 2, y - size / 2), size, size, zorder=3,
                               facecolor=LEG_COLOURS[leg] if loaded else "white",
                               edgecolor=LEG_COLOURS[leg],
                               lw=1.0 if loaded else 2.0, ls="-" if down else (0, (2, 1.5)),
                               alpha=1.0 if down else 0.9))
        if v_off:
            ax.plot([x], [y], marker="x", color="red", ms=9, mew=2.5, zorder=4)
        ax.text(sx * 4.0, sy * 4.0, str(leg), ha="center", va="center", fontsize=7, color="#777777",
                zorder=2)
        cmd = LEG_ACTIONS[f["action"][leg]]
        if cmd in ("h_ex", "h_rt"):  # an arrow from the foot the way the leg is told to move
            d = 1.0 if cmd == "h_ex" else -1.0
            ax.add_patch(FancyArrowPatch((x + d * size / 2, y), (x + d * (size / 2 + 5.5), y), arrowstyle="-|>",
                                         mutation_scale=10, lw=1.8, color="black", zorder=5))
        ty, va = y + sy * (by - hy + 4.5), "bottom" if sy > 0 else "top"
        ax.text(x0, ty, COMMAND_TEXT[cmd], ha="center", va=va, fontsize=7.5,
                fontweight="normal" if cmd == "hold" else "bold", zorder=5)
        off = " ".join(f"{a} off" for a, o in (("h", h_off), ("v", v_off)) if o)
        if off:
            ax.text(x0, ty + sy * 4.2, off, ha="center", va=va, fontsize=7.5, color="red", fontweight="bold",
                    zorder=5)
    ax.set_xlim(-bx - 9, bx + 9)
    ax.set_ylim(-by - 14, by + 14)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for sp in ax.spines.values():
        sp.set_visible(False)


def gait_figure(frames: list[dict], path: Path, title: str, per_row: int = 10) -> None:
    """The gait cycle as the paper's Figs. 8-9 draw it: per frame a schematic of the
    robot seen from above (:func:`_schematic`) with the frame's body motion under it,
    under that (when the frames have them) a close rendered view from the robot's
    right, and below all a plot of the body's cumulative motion over the cycle."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from world.robot import QuadrupedParams

    geometry = QuadrupedParams()
    n = len(frames)
    cols = max(1, -(-n // -(-n // per_row))) if n else 1  # rows of equal length, at most per_row
    chunks = [frames[i: i + cols] for i in range(0, n, cols)] or [[]]
    images = all(f.get("pre_image") is not None for f in frames) and n > 0
    heights = []
    for _ in chunks:
        heights += [1.75] + ([1.0] if images else [])
    heights.append(1.8)
    total = sum(heights) + 1.3
    fig = plt.figure(figsize=(max(2.2 * cols, 8.0), total))
    gs = fig.add_gridspec(len(heights), cols, height_ratios=heights, hspace=0.3, wspace=0.05,
                          top=1 - 1.05 / total, bottom=0.35 / total, left=0.07, right=0.93)
    row = 0
    for c, chunk in enumerate(chunks):
        for j, f in enumerate(chunk):
            i = c * cols + j
            ax = fig.add_subplot(gs[row, j])
            _schematic(ax, f, geometry)
            ax.set_title(f"frame {i + 1}  (tick {f['tick']})", fontsize=8, pad=2)
            ax.set_xlabel(f"dx {f['dx'] * 100:+.1f} cm, dyaw {math.degrees(f['dyaw']):+.1f}\u00b0", fontsize=7.5,
                          labelpad=2)
            if images:
                im = fig.add_subplot(gs[row + 1, j])
                im.imshow(f["pre_image"])
                im.set_axis_off()
        row += 2 if images else 1
    ax = fig.add_subplot(gs[row, :])
    k = np.arange(0, n + 1)
    dx = np.concatenate([[0], np.cumsum([f["dx"] * 100 for f in frames])])
    dy = np.concatenate([[0], np.cumsum([f.get("dy", 0.0) * 100 for f in frames])])
    yaw = np.concatenate([[0], np.degrees(np.cumsum([f["dyaw"] for f in frames]))])
    ax.plot(k, dx, marker="o", ms=3, color="tab:blue", label="forward, dx (cm)")
    ax.plot(k, dy, marker=".", ms=3, color="tab:green", ls=":", label="to the left, dy (cm)")
    ax.set_ylabel("cm", fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(k, yaw, marker="s", ms=3, color="tab:red", ls="--", label="yaw, left + (deg)")
    for a, v in ((ax, np.concatenate([dx, dy])), (ax2, yaw)):  # both zeros in the middle
        lim = 1.15 * max(float(np.abs(v).max()), 0.5)
        a.set_ylim(-lim, lim)
    ax2.set_ylabel("deg", fontsize=8)
    ax.axhline(0, color="#bbbbbb", lw=0.8)
    ax.set_xticks(k, ["start"] + [f"after {i}" for i in range(1, n + 1)], fontsize=7)
    ax.set_xlim(-0.2, n + 0.2)
    ax.tick_params(labelsize=7)
    ax2.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.set_title("the body's motion over the cycle (cumulative, in the heading frame of each frame)", fontsize=8,
                 pad=16)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, frameon=False)
    fig.suptitle(title, fontsize=9.5)
    key = [Patch(facecolor="#888888", edgecolor="#888888", label="foot bears load"),
           Patch(facecolor="white", edgecolor="#888888", lw=2, label="no load"),
           Patch(facecolor="white", edgecolor="#888888", lw=2, ls=(0, (2, 1.5)),
                 label="small, dashed: retracted (up); big: extended (down)"),
           Line2D([], [], color="#999999", lw=1.5, label="horizontal stroke (x3), | centre"),
           Line2D([], [], color="red", marker="x", ls="--", label="failed actuator: h dashed, v \u00d7"),
           Patch(facecolor="#f2f2f2", edgecolor="#555555", hatch="////", label="belly on the ground")]
    fig.legend(handles=key, loc="upper center", bbox_to_anchor=(0.5, 1 - 0.28 / total), ncol=3 if cols < 6 else 6,
               fontsize=7, frameon=False, handlelength=2.2, columnspacing=1.5, title_fontsize=7.5,
               title="seen from above, front to the right; legs 0 front right, 1 front left, 2 rear left, "
                     "3 rear right; commands beside them")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def gait_table(frames: list[dict]) -> str:
    lines = ["| frame | leg0 (FR) | leg1 (FL) | leg2 (RL) | leg3 (RR) | r_e | r_g | r_s | dx (cm) | dyaw (deg) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for i, f in enumerate(frames):
        legs = " | ".join(LEG_ACTIONS[a] for a in f["action"])
        lines.append(f"| {i + 1} | {legs} | {f['r_e']:g} | {f['r_g']:g} | {f['r_s']:g} | {f['dx'] * 100:+.1f} | "
                     f"{math.degrees(f['dyaw']):+.1f} |")
    return "\n".join(lines)


class PaperReport(Report):
    """``[report] kind = "paper"``: the paper's figures and tables (this module's docstring)."""

    def build(self, dep: Deployment, out: Path, wall_s: float | None = None) -> dict:
        return build_paper_report(dep, out, wall_s)


def build_paper_report(dep: Deployment, out: Path, wall_s: float | None = None) -> dict:
    """The report of a finished run in ``out``. One robot: its files in ``out``. Several
    robots (each with its own levels): each robot's files in ``out/<robot>/``, and in
    ``out`` a summary.json with every robot's summary under ``robots`` and a report.md
    that sets them side by side."""
    out = Path(out)
    robots = [r for r in dep.robots if r.levels]
    if not robots:
        raise ValueError(f"report {dep.report.get('kind')!r}: no robot with levels of its own to report on")
    traces = {r.name: read_trace(out / "trace" / f"{r.name}.{r.levels[0].name}.csv") for r in robots}
    wanted = [(i, MODES.index(m)) for i in range(len(dep.phases)) for m in ("forward", "right")]
    try:
        replayed = trace_cycles(dep, traces, {r.name: wanted for r in robots})
        why = "the phase never commanded it"
    except RuntimeError as e:  # e.g. rows lost when a level was killed
        replayed, why = {}, f"the trace cannot be replayed: {e}"
    if len(dep.robots) == 1:
        r = robots[0]
        return _robot_report(dep, out, r, traces[r.name], wanted, replayed.get(r.name, {}), why, wall_s, out)
    summaries = {}
    for r in robots:
        (out / r.name).mkdir(exist_ok=True)
        summaries[r.name] = _robot_report(dep, out, r, traces[r.name], wanted, replayed.get(r.name, {}), why,
                                          wall_s, out / r.name)
    first = next(iter(summaries.values()), {})
    summary = {k: first.get(k) for k in ("deployment", "seed", "ticks", "wall_s", "ticks_per_s")}
    summary["robots"] = summaries
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_robots_markdown(dep, out, summaries)
    return summary


def _robot_report(dep: Deployment, out: Path, robot, rows: list[dict], wanted: list[tuple[int, int]],
                  replayed: dict, why: str, wall_s: float | None, dest: Path) -> dict:
    """One robot's steps, summary, figures and report.md into ``dest``; ``wanted``: the
    (phase, command) pairs to show as gait strips, ``replayed``: those the trace replay drew."""
    name, bottom = robot.name, robot.levels[0]
    many = len(dep.robots) > 1
    summary = analyse(dep, out, wall_s, robot=name, level=bottom.name, rows=rows, dest=dest)
    steps = steps_from_trace(rows)
    figures = plot_learning(steps, dep, summary, dest, robot=name if many else None)
    per_period = {(i, m): period_cycles(rows, steps, i, MODES.index(m)) for i in range(len(dep.phases)) for m in MODES}
    sections = []
    cycles = {k: (p, f, "trace") for k, (p, f) in replayed.items()}
    learned = load_plugin_class(bottom.plugin).adaptive  # else a fixed (scripted) level
    mine = [[f for f in ph.faults if f["robot"] == name] for ph in dep.phases]
    for i, command in wanted:  # the rest: greedy replay of the phase's checkpoint
        path = out / "checkpoints" / f"{name}.{bottom.name}.phase{i}.ckpt"
        if not path.exists():
            path = out / "checkpoints" / f"{name}.{bottom.name}.ckpt"
        if (i, command) not in cycles and path.exists() and learned:
            period, frames = replay_cycle(dep, path, command, [f for fs in mine[: i + 1] for f in fs], robot=name)
            cycles[(i, command)] = (period, frames, f"greedy replay of the phase's checkpoint ({why})")
    for (i, command), (period, frames, how) in sorted(cycles.items()):
        p, mode = dep.phases[i], MODES[command]
        fname = f"gait_{mode}_{p.name}.png"
        label = "limping" if any(mine[: i + 1]) else "intact"
        net = f"net {sum(f['dx'] for f in frames) * 100:+.1f} cm, {math.degrees(sum(f['dyaw'] for f in frames)):+.0f} deg"
        what = f"cycle of {period} frames" if period else f"no repeating cycle, {len(frames)} ticks"
        where = f"ticks {frames[0]['tick']}-{frames[-1]['tick']}" if how == "trace" else "greedy replay"
        who = f"{name}: " if many else ""
        gait_figure(frames, dest / fname, f"{who}{'learned' if learned else 'scripted'} {mode} gait, {label} "
                                    f"(phase '{p.name}', {where}): {what}, {net}")
        figures.append(fname)
        sections.append((p.name, mode, period, frames, fname, how))
    (dest / "figures.json").write_text(json.dumps(figures) + "\n")
    write_markdown(dep, dest, summary, figures, sections, learned, per_period, robot=name if many else None)
    return summary


def write_robots_markdown(dep: Deployment, out: Path, summaries: dict[str, dict]) -> None:
    """The top report.md of a run with several robots: their convergence side by side."""
    first = next(iter(summaries.values()), {})
    how = ("Each robot has its own levels and learns on its own; they share the world." if dep.sharing is None else
           f"Each robot has its own levels; their {', '.join(dep.sharing.levels)} levels share what they learn "
           f"every {dep.sharing.every} ticks, each with the robots under the same faults (docs/collective.md); "
           "they share the world.")
    L = [f"# DACS run '{dep.name}', seed {dep.seed}: {len(summaries)} robots", "",
         f"{first.get('ticks')} ticks, wall {first.get('wall_s')} s ({first.get('ticks_per_s')} ticks/s). " + how, "",
         "| robot | phase | faults | gait | steps | converged at tick (from phase start) | final cost/step "
         "| late progress per 100 ticks |", "|---|---|---|---|---|---|---|---|"]
    for name, s in summaries.items():
        for pname, ph in s["phases"].items():
            faults = ", ".join(f"leg{f['leg']} {f['direction']} off" for f in ph["faults"] if f["robot"] == name)
            for g, v in ph["gaits"].items():
                L.append(f"| {name} | {pname} | {faults or '-'} | {g} | {v['steps']} | {v['converged_at_tick']} | "
                         f"{v['final_cost_per_step']} | {v.get('late_progress_per_100_ticks')} |")
    L += ["", "Late progress: cm forward / backward, degrees left / right (docs/results.md, \"Definitions\").", ""]
    for name in summaries:
        L += [f"## {name}", "", f"[{name}/report.md]({name}/report.md)", "",
              f"![{name}/learning_run.png]({name}/learning_run.png)", ""]
    (out / "report.md").write_text("\n".join(L) + "\n")


def period_table(dep: Deployment, per_period: dict) -> list[str]:
    """Markdown: per phase, per gait, per period its cycle, steps and mean cost."""
    L = ["## Gait periods", "",
         "Per gait and period (in order): the cycle it walked last in the period (a letter per distinct "
         "cycle of (state, action) pairs, and the ticks of its shortest repeat with a step in each; - none "
         "with steps), then its performed steps / their mean cost.", ""]
    for i, p in enumerate(dep.phases):
        n = max((len(per_period.get((i, m), [])) for m in MODES), default=0)
        if not n:
            continue
        L += [f"| {p.name} | " + " | ".join(str(k + 1) for k in range(n)) + " |", "|---" * (n + 1) + "|"]
        for m in MODES:
            cells = [f"{c['cycle'] or '-'}{c['length'] or ''} {c['steps']}/{'-' if c['cost'] is None else c['cost']}"
                     for c in per_period.get((i, m), [])]
            L.append(f"| {m} | " + " | ".join(cells + [""] * (n - len(cells))) + " |")
        L.append("")
    return L


def write_markdown(dep: Deployment, out: Path, summary: dict, figures: list[str], sections: list,
                   learned: bool = True, per_period: dict | None = None, robot: str | None = None) -> None:
    L = [f"# DACS run '{dep.name}', seed {dep.seed}" + (f", robot {robot}" if robot else ""), "",
         f"{summary['ticks']} ticks, {summary['steps']} performed steps, wall {summary['wall_s']} s "
         f"({summary['ticks_per_s']} ticks/s).", ""]
    L += ["## Convergence", "", "| phase | gait | steps | converged at tick (from phase start) | final cost/step "
          "| cycle settled at tick (periods, length) |", "|---|---|---|---|---|---|"]
    for pname, ph in summary["phases"].items():
        for g, v in ph["gaits"].items():
            cyc = v.get("cycle_settled_at_tick")
            cyc = "none" if cyc is None else f"{cyc} ({v['cycle_periods']}, {v['cycle_length']})"
            L.append(f"| {pname} | {g} | {v['steps']} | {v['converged_at_tick']} | {v['final_cost_per_step']} "
                     f"| {cyc} |")
    L += ["", "\"Cycle settled\": from that tick on, every period of the gait walked the same cycle of (state, "
          "action) pairs as its last period (the cycle of the strips below), over that many periods. "
          "It does not depend on where the drive's step boundaries fall within a cycle, as costs per step do."]
    L.append("")
    for pname, ph in summary["phases"].items():
        tr = ph["transitions"]
        L.append(f"- phase {pname}: transitions {tr['count']}, mean cost early {tr['early_mean_cost']}, "
                 f"late {tr['late_mean_cost']}; all gaits converged: {ph['all_converged']}")
    if per_period:
        L += [""] + period_table(dep, per_period)[:-1]
    L += ["", "## Learning curves", ""]
    L += [f"![{f}]({f})" for f in figures if f.startswith("learning_")]
    L += ["", f"## {'Learned' if learned else 'Scripted'} gaits (the last cycle each gait walked in its phase's "
          "last period)", "",
          "The frames are what the robot did: the trace's actions replayed in a fresh world. A cycle is",
          "the latest stretch of three identical repeats of (state, action), each with a performed step.", ""]
    for pname, mode, period, frames, img, how in sections:
        what = f"cycle of {period} frames" if period else f"no repeating cycle; {len(frames)} ticks"
        where = f"ticks {frames[0]['tick']}-{frames[-1]['tick']}" if how == "trace" else how
        L += [f"### {mode}, phase {pname}: {what} ({where})", "", f"![{img}]({img})", "", gait_table(frames), ""]
    L += ["## Reading", ""]
    verdict, late = [], []
    for pname, ph in summary["phases"].items():
        conv = [g for g, v in ph["gaits"].items() if v["converged_at_tick"] is not None]
        verdict.append(f"in phase '{pname}' {len(conv)} of 4 gaits converged ({', '.join(conv) or 'none'})")
        late += [f"{g} ({pname}, at {ph['gaits'][g]['converged_at_tick']})" for g in conv
                 if ph["gaits"][g]["converged_at_tick"] > 0.9 * ph["ticks"]]
    settled = [f"{g} ({pname}) from tick {v['cycle_settled_at_tick']} ({v['cycle_periods']} periods)"
               for pname, ph in summary["phases"].items() for g, v in ph["gaits"].items()
               if (v.get("cycle_periods") or 0) >= 2]
    note = (" Gaits that walked the same cycle in each of their last two or more periods: " + ", ".join(settled)
            + "." if settled else " No gait walked the same cycle in each of its last two periods.")
    if late:
        note += (" Of the converged, " + ", ".join(late) + " converged only in the last tenth of the phase. There the "
                "definition's final level F (the mean of the last 20% of the steps) nearly contains the last "
                "windows, so a tick that late is weak evidence either way: look at the curves and the strips.")
    L.append("This run: " + "; ".join(verdict) + "." + note + " Costs are per performed step as defined in docs/results.md; "
             "a gait whose last period holds no repeating cycle with steps is shown by its last ticks. "
             "Late progress (docs/results.md, \"Definitions\"): " + "; ".join(
                 f"{pname}: " + ", ".join(f"{g} {v.get('late_progress_per_100_ticks')}" for g, v in ph["gaits"].items())
                 for pname, ph in summary["phases"].items()) + " (cm or degrees along the gait per 100 ticks).")
    (out / "report.md").write_text("\n".join(L) + "\n")

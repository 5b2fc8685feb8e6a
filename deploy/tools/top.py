"""What ``dacs top`` shows, computed from what it samples on the bus, and drawn.

Pure logic, no I/O (``deploy/commands/top.py`` samples the bus): a
:class:`TopModel` is fed :class:`Sample` s, one per frame, and gives a
:class:`Frame`, which :func:`render` draws with ``rich`` and
:meth:`Frame.to_dict` gives as JSON.

Where each figure comes from:

* the services: their liveliness tokens, joined with their ``health``
  replies (pid, state, tick counter, rejects), as in ``dacs ps``;
* ticks per second: the change of a service's tick counter between two
  samples over the time between them (none across a restart: the counter
  starts again);
* restarts, exit codes and the phases: the supervisor's status queryable
  (``dacs/_svc/supervisor/health``, :meth:`deploy.run.supervisor.Supervisor.status`);
* each level's learning figures: its telemetry, the trace row of every
  ``telemetry_every``-th tick. An adaptive level's row carries ``progress``,
  the mean cost of each command's last 20 performed steps
  (:class:`services.abm.costs.RecentCosts`); a command is *steady* when that
  mean stayed within 10 % of its latest value over the last 20 changes seen
  in this phase, the live form of the convergence criterion of
  ``services.abm.costs`` (its "converged at" needs the whole phase's steps,
  which only the trace file has). The level's own fields (work, food
  distance, meals...) are shown as they came; a ``*_total`` counter also as
  its rate per 1,000 ticks of the run.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from dacs_bus.lockstep import phase_at

#: fields every adaptive level writes (services.abm.level.AdaptiveLevel.base_fields) and the
#: progress line: shown as the command and the cost table, not among the level's own figures
BASE_FIELDS = frozenset({"command", "state", "action", "judged", "r_e", "r_g", "r_s", "r_t", "performed",
                         "progress"})
#: a bottom level's action, one per leg: world.robot.ACTIONS (paper Eqs. 11-12; not imported: pybullet)
LEG_ACTIONS = ("hold", "v_ex", "v_rt", "h_ex", "h_rt")
STEADY_WINDOW = 20  # changes of the 20-step mean
STEADY_TOL = 0.1  # relative band, as services.abm.costs.converged_at


@dataclass
class Sample:
    """One look at the bus: ``alive`` tokens' keys, ``health`` replies by service name,
    the supervisor's status (None without one), and the telemetry that came since the
    last sample as (robot, level, tick, data)."""

    now: float
    alive: list[str]
    health: dict[str, dict]
    supervisor: dict | None = None
    telemetry: list[tuple[str, str, int, dict]] = field(default_factory=list)


def parse_progress(line: str) -> list[tuple[str, float | None]]:
    """``"fwd 6.0 back 6.1 left - right 1.8"`` -> [("fwd", 6.0), ("back", 6.1), ("left", None), ...]."""
    tok = str(line).split()
    out = []
    for name, v in zip(tok[0::2], tok[1::2]):
        try:
            x = float(v)
        except ValueError:
            x = None
        out.append((name, x if x is None or math.isfinite(x) else None))
    return out


class TickRate:
    """Ticks per second of one counter between successive samples."""

    def __init__(self):
        self._last: tuple[float, int, Any] | None = None
        self.rate: float | None = None

    def update(self, now: float, ticks: int | None, pid: Any) -> float | None:
        if ticks is None:
            self._last, self.rate = None, None
            return None
        last = self._last
        if last is not None and last[2] == pid and ticks >= last[1] and now > last[0]:
            self.rate = (ticks - last[1]) / (now - last[0])
        else:
            self.rate = None  # a first look, or a restarted service's new counter
        self._last = (now, ticks, pid)
        return self.rate


class CostTrack:
    """One command's 20-step mean cost as it changes, within one phase."""

    def __init__(self):
        self.means: deque[float] = deque(maxlen=STEADY_WINDOW)
        self.changes = 0

    def add(self, mean: float | None) -> None:
        if mean is None or (self.means and self.means[-1] == mean):
            return
        self.means.append(mean)
        self.changes += 1

    @property
    def latest(self) -> float | None:
        return self.means[-1] if self.means else None

    @property
    def steady(self) -> bool:
        if len(self.means) < STEADY_WINDOW:
            return False
        f = self.means[-1]
        return all(abs(m - f) <= STEADY_TOL * abs(f) for m in self.means)


class LevelTrack:
    """One level's telemetry: its last row, and its costs per command in this phase."""

    def __init__(self, robot: str, level: str):
        self.robot, self.level = robot, level
        self.tick: int | None = None
        self.row: dict = {}
        self.phase: int | None = None
        self.costs: list[CostTrack] = []
        self.cost_names: list[str] = []

    def feed(self, tick: int, data: dict, phase: int | None) -> None:
        if self.tick is not None and tick < self.tick:  # out of order: keep the newer row
            return
        if phase is not None and phase != self.phase:
            self.costs = []  # steady is per phase
            self.phase = phase
        self.tick, self.row = tick, data
        prog = data.get("progress")
        if isinstance(prog, str) and prog:
            pairs = parse_progress(prog)
            if len(self.costs) != len(pairs):
                self.costs = [CostTrack() for _ in pairs]
            self.cost_names = [n for n, _ in pairs]
            for track, (_, v) in zip(self.costs, pairs):
                track.add(v)

    def figures(self) -> dict[str, Any]:
        """The level's own fields of its last row, and each ``*_total`` counter's rate per
        1,000 ticks of the run (the world's counters, counted from tick 0)."""
        out = {}
        for k, v in self.row.items():
            if k in BASE_FIELDS or v == "" or isinstance(v, (list, dict)):
                continue
            out[k] = v
            if k.endswith("_total") and isinstance(v, (int, float)) and not isinstance(v, bool) and self.tick:
                out[f"{k}_per_1k"] = round(1000.0 * v / (self.tick + 1), 2)  # counted from tick 0
        return out


@dataclass
class Frame:
    """Everything one frame shows; :meth:`to_dict` is ``dacs top --json``'s line."""

    time: float
    deployment: str | None
    tick: int | None
    ticks: int | None
    phase: str | None
    ticks_per_s: float | None
    services: list[dict]
    levels: list[dict]

    def to_dict(self) -> dict:
        return {"time": self.time, "deployment": self.deployment, "tick": self.tick, "ticks": self.ticks,
                "phase": self.phase, "ticks_per_s": self.ticks_per_s, "services": self.services,
                "levels": self.levels}


class TopModel:
    """Feed it a :class:`Sample` per frame; :meth:`frame` is what to show.

    ``names``: for a plugin name, (the names of the ``command`` in a level's
    trace row, which are also the progress line's, of its ``action``), each
    None when unknown (indices are shown)."""

    def __init__(self, names=None):
        self._names = names or (lambda plugin: (None, None))
        self.rates: dict[str, TickRate] = {}
        self.levels: dict[tuple[str, str], LevelTrack] = {}
        self.last: Sample | None = None

    def update(self, s: Sample) -> None:
        phases = [p["ticks"] for p in (s.supervisor or {}).get("phases", [])]
        for robot, level, tick, data in s.telemetry:
            tr = self.levels.get((robot, level))
            if tr is None:
                tr = self.levels[(robot, level)] = LevelTrack(robot, level)
            tr.feed(tick, data, phase_at(phases, tick) if phases else None)
        for name, h in s.health.items():
            self.rates.setdefault(name, TickRate()).update(s.now, h.get("ticks"), h.get("pid"))
        self.last = s

    def frame(self) -> Frame:
        s = self.last
        if s is None:
            raise RuntimeError("no sample yet")
        sup = s.supervisor or {}
        planned = {p["name"]: p for p in sup.get("services", [])}
        rows: dict[str, dict] = {}
        for key in s.alive:
            name, robot, level = service_of(key)
            if name is None:
                continue
            rows[name] = {"name": name, "robot": robot, "level": level}
        for name in planned:  # known to the supervisor, not alive now (restarting, exited)
            if name not in rows:
                p = planned[name]
                rows[name] = {"name": name, "robot": p["robot"], "level": p["level"]}
        services = []
        for name in sorted(rows, key=lambda n: (rows[n]["robot"] == "", n)):
            r = rows[name]
            h = s.health.get(name, {})
            p = planned.get(name, {})
            alive = any(service_of(k)[0] == name for k in s.alive)
            state = h.get("state") if alive and h else p.get("state", "alive" if alive else "gone")
            rate = self.rates.get(name)
            services.append({
                **r, "pid": h.get("pid", p.get("pid")), "state": state, "ticks": h.get("ticks"),
                "ticks_per_s": None if rate is None or rate.rate is None or not h else round(rate.rate, 1),
                "rejects": h.get("rejects_total"), "restarts": p.get("restarts"),
                "exit_codes": p.get("exit_codes"), "uptime_s": h.get("uptime_s"),
            })
        world = next((x for x in services if x["level"] == "world"), None)
        tick = world["ticks"] if world else None
        phases = sup.get("phases", [])
        phase = phases[phase_at([p["ticks"] for p in phases], tick)]["name"] if phases and tick is not None \
            else None
        plugins = {(p["robot"], p["level"]): p.get("plugin") for p in planned.values()}
        levels = [self._level(tr, plugins.get(k)) for k, tr in sorted(self.levels.items())]
        return Frame(time=s.now, deployment=sup.get("deployment"), tick=tick, ticks=sup.get("ticks"), phase=phase,
                     ticks_per_s=world["ticks_per_s"] if world else None, services=services, levels=levels)

    def _level(self, tr: LevelTrack, plugin: str | None) -> dict:
        names, actions = self._names(plugin) if plugin else (None, None)
        full = list(names) if names and len(names) == len(tr.costs) else tr.cost_names
        costs = [{"command": n, "cost": None if t.latest is None else round(t.latest, 2), "changes": t.changes,
                  "steady": t.steady} for n, t in zip(full, tr.costs)]
        return {"name": f"{tr.robot}.{tr.level}", "robot": tr.robot, "level": tr.level, "plugin": plugin,
                "tick": tr.tick, "command": _named(tr.row.get("command"), names),
                "action": _named(tr.row.get("action"), actions), "costs": costs, "figures": tr.figures()}


def _named(i: Any, names: tuple | None) -> Any:
    """An index as its name where there is one; a bottom level's list, one per leg, as leg actions."""
    if isinstance(i, int) and not isinstance(i, bool) and names and 0 <= i < len(names):
        return names[i]
    if isinstance(i, list) and all(type(a) is int and 0 <= a < len(LEG_ACTIONS) for a in i):
        return [LEG_ACTIONS[a] for a in i]
    return i


def service_of(key: str) -> tuple[str | None, str, str]:
    """A liveliness key's (service name, robot, level); (None, "", "") outside the scheme."""
    from dacs_bus import keys

    try:
        p = keys.parse(key)
    except keys.KeyError_:
        return None, "", ""
    if p.robot == "_world":
        return p.level, "", "world"
    if p.robot == "_svc":
        return None, "", ""
    return f"{p.robot}.{p.level}", p.robot, p.level


# --- drawing -----------------------------------------------------------------

def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def _uptime(s: float | None) -> str:
    if s is None:
        return "-"
    s = int(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def render(f: Frame):
    """The frame as ``rich`` renderables (a header line and three tables)."""
    from rich import box
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    head = [f"dacs top · {f.deployment or 'bus'}"]
    if f.tick is not None:
        head.append(f"tick {f.tick}" + (f"/{f.ticks}" if f.ticks else ""))
    if f.phase:
        head.append(f"phase {f.phase}")
    head.append(f"{_fmt(f.ticks_per_s)} ticks/s")
    head.append(time.strftime("%H:%M:%S", time.localtime(f.time)) if f.time > 1e9 else "")
    header = Text("  ·  ".join(h for h in head if h), style="bold")

    svc = Table(title="services", box=box.SIMPLE_HEAD, title_justify="left", pad_edge=False)
    for col, just in (("NAME", "left"), ("ROBOT", "left"), ("PID", "right"), ("STATE", "left"),
                      ("TICKS", "right"), ("TICKS/S", "right"), ("RESTARTS", "right"), ("LAST EXIT", "right"),
                      ("REJECTS", "right"), ("UPTIME", "right")):
        svc.add_column(col, justify=just, no_wrap=True)
    for s in f.services:
        state = s["state"] or "-"
        style = "green" if state == "running" else "yellow" if state in ("starting", "restarting") else "red"
        svc.add_row(s["name"], s["robot"] or "-", _fmt(s["pid"]), Text(state, style=style), _fmt(s["ticks"]),
                    _fmt(s["ticks_per_s"]), _fmt(s["restarts"]), _fmt((s["exit_codes"] or [None])[-1]),
                    _fmt(s["rejects"]), _uptime(s["uptime_s"]))

    lv = Table(title="levels", box=box.SIMPLE_HEAD, title_justify="left", pad_edge=False)
    for col in ("LEVEL", "TICK", "COMMAND", "ACTION", "FIGURES"):
        lv.add_column(col, no_wrap=col != "FIGURES")
    learn = Table(title="learning: cost per step (mean of the last 20 steps)", box=box.SIMPLE_HEAD,
                  title_justify="left", pad_edge=False)
    for col, just in (("LEVEL", "left"), ("COMMAND", "left"), ("COST/STEP", "right"), ("CHANGES SEEN", "right"),
                      ("STEADY", "left")):
        learn.add_column(col, justify=just, no_wrap=True)
    for x in f.levels:
        figs = "  ".join(f"{k} {_fmt(v)}" for k, v in x["figures"].items())
        act = x["action"]
        lv.add_row(x["name"], _fmt(x["tick"]), _fmt(x["command"]),
                   " ".join(map(str, act)) if isinstance(act, list) else _fmt(act), figs)
        for c in x["costs"]:
            learn.add_row(x["name"], c["command"], _fmt(c["cost"]), str(c["changes"]),
                          Text("steady", style="green") if c["steady"] else
                          Text("learning" if c["cost"] is not None else "no steps yet", style="yellow"))
    parts = [header, svc, lv]
    if learn.row_count:
        parts.append(learn)
    return Group(*parts)

"""Deployment files (TOML): what runs, for which robot, with which parameters.

An invalid file stops with :class:`DeploymentError`, whose message names the
file, the field and what was expected. See README "Deployment files" for the
format; ``deploy/paper.toml`` is the full example.
"""
from __future__ import annotations

import copy
import dataclasses
import tomllib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dacs_bus import keys
from dacs_bus.config import DEFAULT_PORT
from dacs_bus.plugin import PluginError, check_params, load_plugin_class

from deploy.run.hosts import LOST_AFTER_S, check_host_field, parse_hosts

RESTART_POLICIES = ("never", "on-failure", "always")


class DeploymentError(ValueError):
    """A deployment file that cannot be run."""


@dataclass
class RestartPolicy:
    """What the supervisor does when a level process dies (``[restart]``, or per level)."""
    policy: str = "on-failure"
    max_restarts: int = 5
    backoff_s: float = 0.2


@dataclass
class LevelDecl:
    name: str
    plugin: str
    params: dict = field(default_factory=dict)
    seed: int | None = None
    restart: RestartPolicy | None = None
    host: str | None = None  # its own host (deploy/run/hosts.py), else its robot's


@dataclass
class RobotDecl:
    name: str
    levels: list[LevelDecl]  # bottom first
    external_controller: str | None = None  # lowest level run outside the deployment (user's own)
    join_phase: int = 0  # its levels start at this phase (before: it holds still, merging what others learn)
    host: str | None = None  # the host its levels run on (deploy/run/hosts.py)

    @property
    def controller(self) -> str:
        return self.external_controller or self.levels[0].name

    @property
    def judge(self) -> LevelDecl | None:
        """The level directly above the bottom one: the judge of the bottom level's
        transitions (r_g, performed steps; the gait drive in deploy/paper.toml).
        None for a robot with fewer than two levels."""
        return self.levels[1] if len(self.levels) > 1 else None


@dataclass
class PhaseDecl:
    name: str
    ticks: int
    faults: list[dict] = field(default_factory=list)


@dataclass
class CollectiveDecl:
    """``[[collective]]``: a level above several robots, commanding the top level of each
    (``below``) on its ``cmd`` key (``services.collective``)."""
    name: str
    plugin: str
    robots: list[str]
    below: str
    params: dict = field(default_factory=dict)


@dataclass
class SharingDecl:
    """``[sharing]``: which levels every robot that has them shares, and every how many ticks."""
    levels: list[str]
    every: int


MAX_SHARE_EVERY = 500  # a share of more ticks' learning could outgrow a bus message (codec.MAX_PAYLOAD)


@dataclass
class Deployment:
    path: Path
    name: str
    seed: int
    job: str
    checkpoint_every: int
    out_base: str
    telemetry_every: int
    port: int
    bus_listen: list[str]
    bus_connect: list[str]
    bus_mode: str
    restart: RestartPolicy
    world_name: str
    world_file: str | None
    world_restart: RestartPolicy | None
    resend_s: float
    phases: list[PhaseDecl]
    robots: list[RobotDecl]
    report: dict
    init_from: str | None = None  # a results folder whose checkpoints every level starts from
    init_phase: int | None = None  # ... its checkpoints at the end of that phase, not the final ones
    collectives: list = field(default_factory=list)  # [[collective]]: CollectiveDecl, levels above several robots
    hosts: dict = field(default_factory=dict)  # [hosts]: name -> deploy.run.hosts.HostDecl (empty: one host)
    lost_after_s: float = LOST_AFTER_S  # [hosts] lost_after_s (deploy/run/hosts.py: LostHostWatch)
    world_host: str | None = None
    sharing: SharingDecl | None = None

    @property
    def ticks(self) -> int:
        return sum(p.ticks for p in self.phases)

    def above_top(self, robot: str) -> str | None:
        """The level above a robot's top level: the collective it is under, else None."""
        return next((c.name for c in self.collectives if robot in c.robots), None)

    def share_plan(self, robot: str, level: str) -> tuple[int, list[str]] | None:
        """(every, the peers: the other robots with a level of that name) if ``level`` shares."""
        if self.sharing is None or level not in self.sharing.levels:
            return None
        peers = [r.name for r in self.robots if r.name != robot and any(lv.name == level for lv in r.levels)]
        return self.sharing.every, peers

    def start_tick(self, robot: str) -> int:
        """The first tick of a robot's levels: that of its ``join_phase``."""
        r = next(x for x in self.robots if x.name == robot)
        return sum(p.ticks for p in self.phases[:r.join_phase])

    def level_seed(self, robot: str, level: LevelDecl) -> int:
        """A level's seed: its own if given, else derived from the run seed and its name."""
        if level.seed is not None:
            return level.seed
        return (self.seed * 1_000_003 + zlib.crc32(f"{robot}.{level.name}".encode())) % (2**32)

    def with_overrides(self, seed: int | None = None, ticks: int | None = None,
                       world_file: str | None = None, sets: list[str] = (),
                       init_from: str | None = None, init_phase: int | None = None) -> "Deployment":
        """``--seed`` replaces the run seed; ``--ticks`` scales every phase in proportion;
        ``--world`` replaces the world file (a path, or relative to the repository);
        ``--set LEVEL.KEY=VALUE`` overrides a level parameter (:func:`apply_set`);
        ``--init DIR`` [``--init-phase N``] starts every level from the checkpoints of
        the earlier run in DIR (:meth:`init_checkpoint`)."""
        d = copy.deepcopy(self)
        for text in sets:
            apply_set(d, text)
        if init_phase is not None and init_from is None and d.init_from is None:
            raise DeploymentError(f"--init-phase {init_phase}: needs --init DIR")
        if init_from is not None:
            d.init_from = str(Path(init_from).resolve())
        if init_phase is not None:
            d.init_phase = int(init_phase)
        if d.init_from is not None and not any(d.init_checkpoint(r.name, lv.name)
                                               for r in d.robots for lv in r.levels):
            names = [f"{r.name}.{lv.name}" for r in d.robots for lv in r.levels]
            raise DeploymentError(f"--init {d.init_from}: no checkpoint for any of the levels {names}; "
                                  f"expected the results folder of a run with some of the same robots and levels")
        if seed is not None:
            d.seed = int(seed)
        if world_file is not None:
            wf = Path(world_file)
            if not wf.exists():
                wf = Path(__file__).resolve().parents[2] / world_file
            if not wf.is_file():
                raise DeploymentError(f"--world {world_file!r}: expected an existing world file (TOML)")
            from world import WorldFileError, load_world_file

            try:
                load_world_file(wf)
            except WorldFileError as e:
                raise DeploymentError(f"--world: {e}") from None
            d.world_file = str(wf.resolve())
        if ticks is not None:
            total = self.ticks
            if ticks < len(d.phases):
                raise DeploymentError(f"--ticks {ticks}: expected at least one tick per phase ({len(d.phases)})")
            acc = 0
            for i, p in enumerate(d.phases):
                if i == len(d.phases) - 1:
                    p.ticks = ticks - acc
                else:
                    p.ticks = max(1, round(ticks * self.phases[i].ticks / total))
                    acc += p.ticks
        return d

    def init_checkpoint(self, robot: str, level: str) -> Path | None:
        """The checkpoint a level starts from (``--init``): ``DIR/checkpoints/ROBOT.LEVEL.ckpt``,
        or with ``--init-phase N`` the one written at the end of phase N; None without --init."""
        if self.init_from is None:
            return None
        tag = "" if self.init_phase is None else f".phase{self.init_phase}"
        ck = Path(self.init_from) / "checkpoints" / f"{robot}.{level}{tag}.ckpt"
        return ck if ck.is_file() else None


def parse_set(text: str) -> tuple[str, list[str], object]:
    """``LEVEL.KEY[.SUBKEY...]=VALUE`` -> (level, key path, value); VALUE is read as TOML,
    else taken as a string."""
    name, sep, raw = text.partition("=")
    parts = name.strip().split(".")
    if not sep or len(parts) < 2 or not all(parts):
        raise DeploymentError(f"--set {text!r}: expected LEVEL.KEY=VALUE, e.g. gait.period_ticks=400")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return parts[0], parts[1:], value


def apply_set(dep: "Deployment", text: str) -> None:
    """Apply one ``--set`` to every robot's level of that name, in place; the level's
    plugin must accept the parameters it makes."""
    level, path, value = parse_set(text)
    hits = [lv for r in dep.robots for lv in r.levels if lv.name == level]
    if not hits:
        names = sorted({lv.name for r in dep.robots for lv in r.levels})
        raise DeploymentError(f"--set {text!r}: no level {level!r}; expected one of {names}")
    for lv in hits:
        d = lv.params
        for k in path[:-1]:
            d = d.setdefault(k, {})
            if not isinstance(d, dict):
                raise DeploymentError(f"--set {text!r}: {k!r} is not a table")
        d[path[-1]] = value
        try:
            check_params(load_plugin_class(lv.plugin), lv.params)
        except (ValueError, TypeError, KeyError) as e:
            raise DeploymentError(f"--set {text!r}: not accepted by plugin {lv.plugin!r}: {e}") from None


class _Reader:
    """Typed access to a TOML table with errors naming file and field."""

    def __init__(self, path: Path, table: dict, where: str):
        self.path, self.t, self.where = path, table, where
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, expected: str, got: Any = None) -> None:
        g = "" if got is None else f", got {got!r}"
        raise DeploymentError(f"{self.path}: field '{self._name(key)}': expected {expected}{g}")

    def get(self, key: str, kind: type | tuple, default: Any = ..., expected: str | None = None):
        self.used.add(key)
        if key not in self.t:
            if default is ...:
                self.fail(key, f"{expected or _kind_name(kind)} (the field is required)")
            return default
        v = self.t[key]
        ok = isinstance(v, kind) and not (isinstance(v, bool) and kind in (int, float, (int, float)))
        if not ok:
            self.fail(key, expected or _kind_name(kind), v)
        return v

    def table(self, key: str, required: bool = False) -> "_Reader":
        v = self.get(key, dict, ... if required else {})
        return _Reader(self.path, v, self._name(key))

    def tables(self, key: str, required: bool = False) -> list["_Reader"]:
        v = self.get(key, list, ... if required else [], expected="an array of tables")
        out = []
        for i, x in enumerate(v):
            if not isinstance(x, dict):
                self.fail(f"{key}[{i}]", "a table", x)
            out.append(_Reader(self.path, x, f"{self._name(key)}[{i}]"))
        return out

    def done(self) -> None:
        extra = sorted(set(self.t) - self.used)
        if extra:
            raise DeploymentError(f"{self.path}: field '{self._name(extra[0])}': unknown field "
                                  f"(expected one of {sorted(self.used)})")


def _kind_name(kind) -> str:
    names = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
             dict: "a table", list: "an array"}
    if isinstance(kind, tuple):
        return "a number" if set(kind) == {int, float} else " or ".join(names[k] for k in kind)
    return names.get(kind, kind.__name__)


def _restart(r: _Reader) -> RestartPolicy:
    default = RestartPolicy()
    policy = r.get("policy", str, default.policy)
    if policy not in RESTART_POLICIES:
        r.fail("policy", f"one of {RESTART_POLICIES}", policy)
    max_restarts = r.get("max_restarts", int, default.max_restarts)
    if max_restarts < 0:
        r.fail("max_restarts", "an integer >= 0", max_restarts)
    backoff = float(r.get("backoff_s", (int, float), default.backoff_s))
    if backoff < 0:
        r.fail("backoff_s", "a number >= 0", backoff)
    r.done()
    return RestartPolicy(policy, max_restarts, backoff)


def _name(r: _Reader, key: str, kind: str) -> str:
    v = r.get(key, str)
    try:
        return keys.check_name(kind, v)
    except keys.KeyError_ as e:
        r.fail(key, str(e).split(": ", 1)[-1], v)


def _check_plugin(r: _Reader, name: str, params: dict, bottom: bool) -> type:
    """The plugin exists, sits at the right place and accepts its params; its class."""
    try:
        cls = load_plugin_class(name)
    except PluginError as e:
        r.fail("plugin", f"an installed level plugin ({e})", name)
    if cls.bottom != bottom:
        where = "the bottom level (first in the list)" if cls.bottom else "a level above the bottom"
        r.fail("plugin", f"a plugin fit for this place; {name!r} can only be {where}", name)
    try:
        check_params(cls, params)
    except (ValueError, TypeError, KeyError) as e:
        r.fail("params", f"parameters accepted by plugin {name!r}: {e}")
    return cls


def _check_contract(r: _Reader, name: str, cls: type, below: LevelDecl) -> None:
    """A level's ``actions`` are the ``commands`` of the level below: a command goes down
    as its index, so both must name the same commands in the same order."""
    accepts = tuple(load_plugin_class(below.plugin).commands)
    if tuple(cls.actions) != accepts:
        raise DeploymentError(f"{r.path}: field '{r._name('plugin')}': plugin {name!r} sends commands "
                              f"{list(cls.actions)} but the level below ({below.name!r}, plugin {below.plugin!r}) "
                              f"accepts {list(accepts)} (a command goes down as its index: the same names, "
                              f"in the same order)")


def _report(r: _Reader) -> dict:
    """The [report] table: an installed report kind (``deploy.reports.plugin``) and the fields it takes."""
    from deploy.reports.plugin import ReportError, load_report

    kind = r.get("kind", str)
    try:
        cls = load_report(kind)
    except ReportError as e:
        r.fail("kind", f"an installed report kind ({e})", kind)
    params = {k: r.get(k, object) for k in cls.fields if k in r.t}
    r.done()
    try:
        cls(params)
    except (ValueError, TypeError, KeyError) as e:
        r.fail("kind", f"fields accepted by report {kind!r}: {e}")
    return {"kind": kind, **params}


def _sharing(r: _Reader, robots: list[RobotDecl]) -> SharingDecl:
    """The [sharing] table: levels that at least two robots have, adaptive (their learner
    exports and merges what it learned), and the exchange period."""
    levels = r.get("levels", list, expected="an array of level names")
    if not levels or not all(isinstance(x, str) for x in levels) or len(set(levels)) != len(levels):
        r.fail("levels", "a non-empty array of distinct level names, e.g. [\"locomotion\"]", levels)
    for name in levels:
        have = [(rb, lv) for rb in robots for lv in rb.levels if lv.name == name]
        if len(have) < 2:
            r.fail("levels", f"levels that at least two robots have (level {name!r}: "
                             f"{len(have)} robot{'s' if len(have) != 1 else ''})", levels)
        for rb, lv in have:
            if not callable(getattr(load_plugin_class(lv.plugin), "share_export", None)):
                r.fail("levels", f"adaptive levels, whose learner can share (robot {rb.name!r}'s level "
                                 f"{name!r} has plugin {lv.plugin!r})", levels)
    every = r.get("every", int, 50)
    if not 1 <= every <= MAX_SHARE_EVERY:
        r.fail("every", f"ticks between exchanges, 1..{MAX_SHARE_EVERY}", every)
    r.done()
    return SharingDecl(list(levels), every)


def _collectives(top: _Reader, robots: list[RobotDecl]) -> list[CollectiveDecl]:
    """The [[collective]] tables: each over distinct robots of the deployment, none under two,
    commanding each robot's top level (``below``), whose commands are its plugin's actions."""
    out: list[CollectiveDecl] = []
    under: dict[str, str] = {}
    by = {r.name: r for r in robots}
    for cr in top.tables("collective"):
        name = _name(cr, "name", "collective")
        plugin = cr.get("plugin", str)
        rnames = cr.get("robots", list, expected="an array of robot names")
        below = _name(cr, "below", "level")
        params = cr.get("params", dict, {})
        cr.done()
        if not rnames or len(set(map(str, rnames))) != len(rnames):
            cr.fail("robots", "a non-empty array of distinct robot names", rnames)
        for rn in rnames:
            if rn not in by:
                cr.fail("robots", f"robots of this deployment ({', '.join(by)})", rn)
            if rn in under:
                cr.fail("robots", f"robots under no other collective ({rn!r} is under {under[rn]!r})", rn)
            top_level = by[rn].levels[-1] if by[rn].levels else None
            if top_level is None or top_level.name != below:
                cr.fail("below", f"the top level of robot {rn!r} "
                                 f"({top_level.name if top_level else 'it has none'!r})", below)
            under[rn] = name
        try:
            cls = load_plugin_class(plugin)
        except PluginError as e:
            cr.fail("plugin", f"an installed level plugin ({e})", plugin)
        try:
            check_params(cls, {**params, "robots": list(rnames)})
        except (ValueError, TypeError, KeyError) as e:
            cr.fail("params", f"parameters accepted by plugin {plugin!r}: {e}")
        for rn in rnames:
            lv = by[rn].levels[-1]
            accepts = tuple(load_plugin_class(lv.plugin).commands)
            if tuple(cls.actions) != accepts:
                cr.fail("plugin", f"a plugin whose commands are those robot {rn!r}'s {below!r} level "
                                  f"(plugin {lv.plugin!r}) accepts, {list(accepts)[:3]}...", plugin)
        out.append(CollectiveDecl(name, plugin, list(rnames), below, params))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        top.fail("collective", "distinct collective names", names)
    return out


def load_deployment(path: str | Path) -> Deployment:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise DeploymentError(f"{path}: no such deployment file") from None
    except tomllib.TOMLDecodeError as e:
        raise DeploymentError(f"{path}: not valid TOML: {e}") from None
    top = _Reader(path, data, "")

    run = top.table("run", required=True)
    name = _name(run, "name", "deployment")
    seed = run.get("seed", int, 0)
    job = run.get("job", str, "world")
    checkpoint_every = run.get("checkpoint_every", int, 1000)
    if checkpoint_every < 0:
        run.fail("checkpoint_every", "an integer >= 0 (0: only at the end)", checkpoint_every)
    out_base = run.get("out", str, "results")
    telemetry_every = run.get("telemetry_every", int, 10)
    if telemetry_every < 1:
        run.fail("telemetry_every", "an integer >= 1 (1: every tick)", telemetry_every)
    run.done()

    bus = top.table("bus")
    port = bus.get("port", int, DEFAULT_PORT)
    if not 0 < port < 65536:
        bus.fail("port", "a TCP port 1..65535", port)
    bus_mode = bus.get("mode", str, "peer")
    if bus_mode not in ("peer", "client"):
        bus.fail("mode", "'peer' (services link directly) or 'client' (everything through the router)", bus_mode)
    listen = bus.get("listen", list, [])
    connect = bus.get("connect", list, [])
    for k, v in (("listen", listen), ("connect", connect)):
        if not all(isinstance(e, str) and "/" in e for e in v):
            bus.fail(k, "an array of Zenoh endpoints such as 'tcp/10.0.0.2:7447'", v)
    bus.done()

    restart = _restart(top.table("restart"))
    hosts, lost_after_s = parse_hosts(top.table("hosts")) if "hosts" in top.t else ({}, LOST_AFTER_S)

    world = top.table("world")
    world_host = check_host_field(world, "host", hosts, required=True, what="the world")
    world_name = keys.check_name("world", world.get("name", str, "world"))
    world_file = world.get("file", str, None)
    if world_file is not None:
        wf = (path.parent / world_file) if not Path(world_file).is_absolute() else Path(world_file)
        if not wf.exists():
            alt = Path(__file__).resolve().parents[2] / world_file
            if not alt.exists():
                world.fail("file", "an existing world file (relative to the deployment file)", world_file)
            wf = alt
        world_file = str(wf.resolve())
    resend_s = float(world.get("resend_s", (int, float), 0.5))
    world_restart = _restart(world.table("restart")) if "restart" in world.t else None
    world.done()

    robots: list[RobotDecl] = []
    for rr in top.tables("robots", required=True):
        rname = _name(rr, "name", "robot")
        levels = []
        source = rr.get("levels_from", str, None)
        if source is not None:  # a copy of an earlier robot's levels (a collective of alike robots)
            if "levels" in rr.t or "external_controller" in rr.t:
                rr.fail("levels_from", "no levels or external_controller beside levels_from", source)
            src = next((r for r in robots if r.name == source and r.levels), None)
            if src is None:
                rr.fail("levels_from", f"the name of an earlier robot with levels "
                                       f"({', '.join(r.name for r in robots if r.levels) or 'none yet'})", source)
            levels = [dataclasses.replace(lv, params=copy.deepcopy(lv.params), host=None) for lv in src.levels]
        for lr in rr.tables("levels"):
            lname = _name(lr, "name", "level")
            if lname == keys.WORLD_LEVEL:
                lr.fail("name", "a level name other than 'world'", lname)
            plugin = lr.get("plugin", str)
            params = lr.get("params", dict, {})
            lseed = lr.get("seed", int, None)
            lrestart = _restart(lr.table("restart")) if "restart" in lr.t else None
            lhost = check_host_field(lr, "host", hosts, required=False, what="the level")
            lr.done()
            cls = _check_plugin(lr, plugin, params, bottom=not levels)
            if levels:
                _check_contract(lr, plugin, cls, levels[-1])
            levels.append(LevelDecl(lname, plugin, params, lseed, lrestart, lhost))
        external = rr.get("external_controller", str, None)
        if external is not None:
            external = _name(rr, "external_controller", "level")
            if levels:
                rr.fail("levels", "no levels for a robot with an external_controller")
        elif not levels:
            rr.fail("levels", "at least one level (bottom first), or external_controller")
        names = [lv.name for lv in levels]
        if len(set(names)) != len(names):
            rr.fail("levels", "distinct level names", names)
        join_phase = rr.get("join_phase", int, 0)
        if join_phase < 0 or (join_phase and external is not None):
            rr.fail("join_phase", "an integer >= 0 (the phase its levels start at), for a robot with levels",
                    join_phase)
        rhost = check_host_field(rr, "host", hosts, required=any(lv.host is None for lv in levels),
                                 what="the robot's levels")
        rr.done()
        robots.append(RobotDecl(rname, levels, external, join_phase, host=rhost))
    rnames = [r.name for r in robots]
    if len(set(rnames)) != len(rnames):
        top.fail("robots", "distinct robot names", rnames)

    phases: list[PhaseDecl] = []
    for pr in top.tables("phases", required=True):
        pname = pr.get("name", str)
        ticks = pr.get("ticks", int)
        if ticks < 1:
            pr.fail("ticks", "an integer >= 1", ticks)
        faults = []
        for i, fr in enumerate(pr.tables("faults")):
            robot = fr.get("robot", str)
            if robot not in rnames:
                fr.fail("robot", f"one of the robots {rnames}", robot)
            leg = fr.get("leg", int)
            if not 0 <= leg <= 3:
                fr.fail("leg", "0..3 (0 front right, 1 front left, 2 rear left, 3 rear right)", leg)
            direction = fr.get("direction", str)
            if direction not in ("v", "h"):
                fr.fail("direction", "'v' (vertical) or 'h' (horizontal)", direction)
            disabled = fr.get("disabled", bool, True)
            fr.done()
            faults.append({"robot": robot, "leg": leg, "direction": direction, "disabled": disabled})
        pr.done()
        phases.append(PhaseDecl(pname, ticks, faults))
    if not phases:
        top.fail("phases", "at least one phase")
    for i, r in enumerate(robots):
        if r.join_phase >= len(phases):
            top.fail(f"robots[{i}].join_phase", f"a phase index 0..{len(phases) - 1}", r.join_phase)
    sharing = _sharing(top.table("sharing"), robots) if "sharing" in top.t else None

    report = _report(top.table("report")) if "report" in top.t else {}
    collectives = _collectives(top, robots)
    service_names = {world_name} | {f"{r.name}.{lv.name}" for r in robots for lv in r.levels}
    if job not in service_names:
        run.fail("job", f"one of the services {sorted(service_names)}", job)
    top.done()
    return Deployment(path=path, name=name, seed=seed, job=job, checkpoint_every=checkpoint_every,
                      out_base=out_base, telemetry_every=telemetry_every, port=port, bus_listen=listen, bus_connect=connect, bus_mode=bus_mode,
                      restart=restart,
                      world_name=world_name, world_file=world_file, world_restart=world_restart,
                      resend_s=resend_s, phases=phases, robots=robots, report=report, collectives=collectives, sharing=sharing,
                      hosts=hosts, world_host=world_host, lost_after_s=lost_after_s)

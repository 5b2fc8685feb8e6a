"""Landscape description (:class:`WorldSpec`) and its TOML world file (paper Sec. 5).

A world is flat ground plus optional ramps, plateaus, cliffs, walls and substance
regions, robot start poses, physics settings, food items, what happens after a fall and a map
of rooms and doorways. All lengths in metres, angles in
degrees, x/y in the world frame (z up). Example (see ``world/landscape.toml``)::

    name = "demo"
    floor_z = -1.0                 # a body below this z counts as fallen
    robot_spacing = 2.0            # auto start poses: robots i at (0, i*spacing)

    [ground]                       # the infinite ground plane at z = 0
    enabled = true
    friction = 1.0

    [physics]                      # optional, see world.sim.PhysicsParams
    timestep = 0.008333
    substeps = 18

    [[ramps]]                      # a wedge rising from z=base_z at its low edge
    center = [3.0, 0.0]            # centre of its footprint
    length = 1.0                   # horizontal length along the uphill direction
    width = 1.0
    slope_deg = 10.0               # 0 < slope_deg <= 45
    yaw_deg = 0.0                  # uphill direction (0 = +x)

    [[plateaus]]                   # a raised box, top at z = height
    center = [4.5, 0.0]
    size = [2.0, 1.0]
    height = 0.176
    yaw_deg = 0.0

    [[cliffs]]                     # a mesa: a plateau at least CLIFF_MIN_HEIGHT high;
    center = [0.0, 6.0]            # walking off its edge is a fall
    size = [2.0, 2.0]
    height = 0.5

    [[walls]]
    center = [0.0, -1.5]
    length = 4.0
    thickness = 0.05
    height = 0.3
    yaw_deg = 0.0                  # direction of its length

    [[substances]]                 # a rectangular region of the surface
    name = "ice"                   # ice, mud, food, water, sand have defaults
    center = [-2.0, 0.0]
    size = [1.0, 1.0]
    friction = 0.05                # factor on the feet's friction inside it
    drag = 0.0                     # N s/m, force -drag*v on the body inside it

    [[robots]]
    name = "r0"
    position = [0.0, 0.0]          # z is found on the terrain
    yaw_deg = 0.0

    [food]                         # optional: food items a robot eats by standing on one
    items = [[1.5, 0.0], [-1.0, 2.0]]  # where they lie at the start (x, y)
    radius = 0.15                  # eaten when a body centre comes within this (horizontally)
    respawn = "random"             # where an eaten item comes back: "random" (in region),
                                   # "same" (where it was) or "never"
    region = [-3.0, 3.0, -3.0, 3.0]  # xmin, xmax, ymin, ymax; required for "random"
    respawn_delay_ticks = 0        # ticks an eaten item stays away (0: back at once)
    clearance = 0.3                # a random spot keeps this far from walls, cliffs, robots
    colour = [0.1, 0.85, 0.1]      # of its visual-only marker

    [falls]                        # optional
    reset_after_ticks = 50         # a fallen robot is put back at its start pose this many
                                   # ticks after it fell (absent: it stays fallen until reset)

    [[rooms]]                      # optional: a map for a level that plans (world/rooms.toml);
    name = "west"                  # no bodies: the walls between rooms are [[walls]]
    region = [-3.0, 0.0, -3.0, 3.0]  # xmin, xmax, ymin, ymax: the room's floor, walls included;
                                   # half-open (xmin <= x < xmax), so a shared edge is one room's
    [[rooms]]
    name = "east"
    region = [0.0, 3.0, -3.0, 3.0]

    [[doorways]]                   # a way from one room into another (needs [[rooms]])
    center = [0.0, 2.1]            # its centre, on the wall line: within DOORWAY_REACH of both
    rooms = ["west", "east"]       # the two rooms it joins

Food and fall resets are the simulation's (world.sim.Simulation: "Food", "Falls");
food is not a substance: a ``[[substances]]`` region named "food" is only a patch of
surface under the body. Rooms and doorways only add readings (``room``, ``doorways``,
``food_room``: world/sensors.py); nothing checks them against the walls. Any invalid
content, unknown keys included, raises :class:`WorldFileError` naming the file, the field
(e.g. ``ramps[1].slope_deg``) and what was expected.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# A cliff must be high enough that walking off it counts as a fall (sensors.FALL_DROP_M).
CLIFF_MIN_HEIGHT = 0.2
# A doorway's centre lies at most this far (m) from each of its two rooms' regions: on the
# wall line between them, which a wall's thickness may put just outside one of them.
DOORWAY_REACH = 0.15
NO_ROOM = -1             # WorldSpec.room_at of a point in no room (the ``room`` reading)

# name -> (friction factor, drag N s/m) used when a substance omits them. Measured: 16
# ticks of the forward gait move the robot 0.327 m on ground, 0.308 m in mud, 0.283 m in
# sand, 0.164 m in water and 0.057 m on ice.
SUBSTANCE_DEFAULTS: dict[str, tuple[float, float]] = {
    "ground": (1.0, 0.0),
    "ice": (0.05, 0.0),
    "mud": (1.5, 12.0),
    "sand": (0.8, 4.0),
    "water": (0.6, 20.0),
    "food": (1.0, 0.0),
}
_SUBSTANCE_COLOURS: dict[str, tuple[float, float, float]] = {
    "ice": (0.75, 0.9, 1.0),
    "mud": (0.4, 0.27, 0.13),
    "sand": (0.9, 0.8, 0.5),
    "water": (0.2, 0.4, 0.9),
    "food": (0.2, 0.8, 0.2),
}
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


class WorldFileError(ValueError):
    """Invalid world file or world description; the message names file, field, expectation."""


@dataclass(frozen=True)
class PhysicsParams:
    """Simulation stepping (s). One tick = ``substeps`` * ``timestep`` of simulated time."""

    timestep: float = 0.01            # s per stepSimulation
    substeps: int = 20                # stepSimulation calls per tick (0.2 s)
    solver_iterations: int = 10
    settle_substeps: int = 60         # at construction, before the first readings
    gravity: float = 9.81             # m/s^2
    # false (default): Bullet's pyramid approximation of friction; true: its implicit friction
    # cone (Bullet's own default). With the skid feet, a fixed gait cycle varies about twice as
    # much from cycle to cycle with the cone, and more with the heading (docs/world.md)
    cone_friction: bool = False
    # "bullet" (default): Bullet computes the feet's friction; "anchor": our own, in the foot's
    # frame, the same at every heading (world/foot_friction.py)
    foot_contact: str = "bullet"
    # what a disabled horizontal actuator leaves of its leg (world/sim.py, "Faults"): "free"
    # (default): the carriage slides freely and its foot keeps its friction, so the end stops
    # still pass horizontal force; "no_traction": its foot also has no friction, so the leg
    # carries only vertical load (the paper's "unable to apply any horizontal force")
    h_fault: str = "free"


@dataclass(frozen=True)
class Ground:
    enabled: bool = True
    friction: float = 1.0


@dataclass(frozen=True)
class Ramp:
    center: tuple[float, float]
    length: float
    width: float
    slope_deg: float
    yaw_deg: float = 0.0
    base_z: float = 0.0
    friction: float = 1.0

    @property
    def rise(self) -> float:
        return self.length * math.tan(math.radians(self.slope_deg))


@dataclass(frozen=True)
class Plateau:
    center: tuple[float, float]
    size: tuple[float, float]
    height: float
    yaw_deg: float = 0.0
    friction: float = 1.0


@dataclass(frozen=True)
class Wall:
    center: tuple[float, float]
    length: float
    thickness: float = 0.05
    height: float = 0.3
    yaw_deg: float = 0.0
    friction: float = 0.5


@dataclass(frozen=True)
class Substance:
    name: str
    center: tuple[float, float]
    size: tuple[float, float]
    yaw_deg: float = 0.0
    friction: float = 1.0             # factor on the feet's friction inside the region
    drag: float = 0.0                 # N s/m on the body inside the region
    colour: tuple[float, float, float] = (0.6, 0.6, 0.6)

    def contains(self, x: float, y: float) -> bool:
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        dx, dy = x - self.center[0], y - self.center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        return abs(u) <= self.size[0] / 2 and abs(v) <= self.size[1] / 2


@dataclass(frozen=True)
class Food:
    """Food items (``[food]``); see :class:`~world.sim.Simulation`, "Food"."""

    items: tuple[tuple[float, float], ...]
    radius: float = 0.15                                   # m
    respawn: str = "random"                                # "random", "same" or "never"
    region: tuple[float, float, float, float] | None = None  # xmin, xmax, ymin, ymax (m)
    respawn_delay_ticks: int = 0
    clearance: float = 0.3                                 # m
    colour: tuple[float, float, float] = (0.1, 0.85, 0.1)


@dataclass(frozen=True)
class Falls:
    """What happens to a fallen robot (``[falls]``): put back at its start pose
    ``reset_after_ticks`` ticks after it fell; None: it stays fallen until reset."""

    reset_after_ticks: int | None = None


@dataclass(frozen=True)
class Room:
    """A named floor region of the world's map (``[[rooms]]``); its walls are ``[[walls]]``."""

    name: str
    region: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax (m), walls included

    def contains(self, x: float, y: float) -> bool:
        """Half-open (xmin <= x < xmax, ymin <= y < ymax): a point on an edge two rooms share
        is in one of them only."""
        x0, x1, y0, y1 = self.region
        return x0 <= x < x1 and y0 <= y < y1


@dataclass(frozen=True)
class Doorway:
    """A way between two rooms (``[[doorways]]``): its centre and the two rooms it joins, as
    indices into :attr:`WorldSpec.rooms` (the world file names them)."""

    center: tuple[float, float]
    rooms: tuple[int, int]
    axis: tuple[float, float] = (1.0, 0.0)  # unit vector across it, from rooms[0] into rooms[1]


@dataclass(frozen=True)
class RobotStart:
    name: str
    position: tuple[float, float]
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class WorldSpec:
    """A landscape. ``WorldSpec()`` is the flat default world (same as world/flat.toml)."""

    name: str = "flat"
    description: str = field(default="", compare=False)
    floor_z: float = -1.0
    robot_spacing: float = 2.0
    ground: Ground = field(default_factory=Ground)
    physics: PhysicsParams = field(default_factory=PhysicsParams)
    ramps: tuple[Ramp, ...] = ()
    plateaus: tuple[Plateau, ...] = ()
    cliffs: tuple[Plateau, ...] = ()
    walls: tuple[Wall, ...] = ()
    substances: tuple[Substance, ...] = ()
    robots: tuple[RobotStart, ...] = ()
    food: Food | None = None
    falls: Falls = field(default_factory=Falls)
    rooms: tuple[Room, ...] = ()
    doorways: tuple[Doorway, ...] = ()
    source: str = field(default="<default>", compare=False)

    def start_for(self, robot: str, index: int) -> RobotStart:
        """The start pose of ``robot``: from the file, else auto-spaced along +y."""
        for r in self.robots:
            if r.name == robot:
                return r
        return RobotStart(robot, (0.0, index * self.robot_spacing), 0.0)

    def substance_at(self, x: float, y: float) -> Substance | None:
        """The substance region containing (x, y); later regions take priority."""
        for s in reversed(self.substances):
            if s.contains(x, y):
                return s
        return None

    def room_at(self, x: float, y: float) -> int:
        """Index of the first room whose region holds (x, y) (:meth:`Room.contains`);
        :data:`NO_ROOM` (-1) if none does."""
        for i, room in enumerate(self.rooms):
            if room.contains(x, y):
                return i
        return NO_ROOM


# ---------------------------------------------------------------- parsing

class _Ctx:
    def __init__(self, source: str):
        self.source = source

    def fail(self, fieldname: str, expected: str, got: Any) -> None:
        where = f"{fieldname}: " if fieldname else ""
        raise WorldFileError(f"{self.source}: {where}expected {expected}, got {got!r}")

    def table(self, data: Any, fieldname: str, allowed: dict[str, Any], required=()) -> dict:
        if not isinstance(data, dict):
            self.fail(fieldname, "a table", data)
        for key in data:
            if key not in allowed:
                where = f"{fieldname}.{key}" if fieldname else key
                raise WorldFileError(f"{self.source}: {where}: unknown key, expected one of: "
                                     + ", ".join(sorted(allowed)))
        out = {}
        for key in required:
            if key not in data:
                where = f"{fieldname}.{key}" if fieldname else key
                raise WorldFileError(f"{self.source}: {where}: missing, expected this required key")
        for key, conv in allowed.items():
            if key in data:
                where = f"{fieldname}.{key}" if fieldname else key
                out[key] = conv(self, data[key], where)
        return out


def _number(lo=None, hi=None, lo_open=False, hi_open=False):
    def conv(ctx: _Ctx, v: Any, where: str) -> float:
        rng = ""
        if lo is not None or hi is not None:
            lo_s = "" if lo is None else (f"> {lo}" if lo_open else f">= {lo}")
            hi_s = "" if hi is None else (f"< {hi}" if hi_open else f"<= {hi}")
            rng = " " + " and ".join(s for s in (lo_s, hi_s) if s)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            ctx.fail(where, "a finite number" + rng, v)
        v = float(v)
        if lo is not None and (v < lo or (lo_open and v == lo)):
            ctx.fail(where, "a number" + rng, v)
        if hi is not None and (v > hi or (hi_open and v == hi)):
            ctx.fail(where, "a number" + rng, v)
        return v
    return conv


def _integer(lo: int, hi: int):
    def conv(ctx: _Ctx, v: Any, where: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            ctx.fail(where, f"an integer from {lo} to {hi}", v)
        return v
    return conv


def _vec(n: int, lo=None, lo_open=False):
    item = _number(lo, lo_open=lo_open)

    def conv(ctx: _Ctx, v: Any, where: str) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            what = f"a list of {n} numbers" + ("" if lo is None else f" each {'>' if lo_open else '>='} {lo}")
            ctx.fail(where, what, v)
        return tuple(item(ctx, x, f"{where}[{i}]") for i, x in enumerate(v))
    return conv


def _bool(ctx: _Ctx, v: Any, where: str) -> bool:
    if not isinstance(v, bool):
        ctx.fail(where, "true or false", v)
    return v


def _one_of(*options: str):
    def check(ctx: _Ctx, v: Any, where: str) -> str:
        if v not in options:
            ctx.fail(where, " or ".join(f'"{o}"' for o in options), v)
        return v
    return check


def _text(ctx: _Ctx, v: Any, where: str) -> str:
    if not isinstance(v, str):
        ctx.fail(where, "a string", v)
    return v


def _name(ctx: _Ctx, v: Any, where: str) -> str:
    if not isinstance(v, str) or not _NAME_RE.match(v):
        ctx.fail(where, "a name of letters, digits, '_' or '-' (not starting with a digit)", v)
    return v


def _colour(ctx: _Ctx, v: Any, where: str) -> tuple[float, float, float]:
    item = _number(0.0, 1.0)
    if not isinstance(v, list) or len(v) != 3:
        ctx.fail(where, "a list of 3 numbers from 0 to 1 (r, g, b)", v)
    return tuple(item(ctx, x, f"{where}[{i}]") for i, x in enumerate(v))


_POS = _number(0.0, lo_open=True)
_FRICTION = _number(0.0, 10.0)
_YAW = _number(-360.0, 360.0)
_Z = _number(-100.0, 100.0)


def _list_of(ctx: _Ctx, data: Any, key: str, parse_one) -> tuple:
    if not isinstance(data, list):
        ctx.fail(key, "an array of tables ([[" + key + "]])", data)
    return tuple(parse_one(ctx, item, f"{key}[{i}]") for i, item in enumerate(data))


def _ramp(ctx: _Ctx, d: Any, where: str) -> Ramp:
    t = ctx.table(d, where, {
        "center": _vec(2), "length": _POS, "width": _POS,
        "slope_deg": _number(0.0, 45.0, lo_open=True), "yaw_deg": _YAW, "base_z": _Z,
        "friction": _FRICTION,
    }, required=("center", "length", "width", "slope_deg"))
    return Ramp(**t)


def _plateau(ctx: _Ctx, d: Any, where: str, min_height: float = 0.0) -> Plateau:
    t = ctx.table(d, where, {
        "center": _vec(2), "size": _vec(2, 0.0, lo_open=True),
        "height": _number(min_height, 100.0, lo_open=(min_height == 0.0)),
        "yaw_deg": _YAW, "friction": _FRICTION,
    }, required=("center", "size", "height"))
    return Plateau(**t)


def _cliff(ctx: _Ctx, d: Any, where: str) -> Plateau:
    return _plateau(ctx, d, where, min_height=CLIFF_MIN_HEIGHT)


def _wall(ctx: _Ctx, d: Any, where: str) -> Wall:
    t = ctx.table(d, where, {
        "center": _vec(2), "length": _POS, "thickness": _POS, "height": _POS,
        "yaw_deg": _YAW, "friction": _FRICTION,
    }, required=("center", "length"))
    return Wall(**t)


def _substance(ctx: _Ctx, d: Any, where: str) -> Substance:
    t = ctx.table(d, where, {
        "name": _name, "center": _vec(2), "size": _vec(2, 0.0, lo_open=True), "yaw_deg": _YAW,
        "friction": _FRICTION, "drag": _number(0.0, 1000.0), "colour": _colour,
    }, required=("name", "center", "size"))
    fr, dr = SUBSTANCE_DEFAULTS.get(t["name"], (1.0, 0.0))
    t.setdefault("friction", fr)
    t.setdefault("drag", dr)
    t.setdefault("colour", _SUBSTANCE_COLOURS.get(t["name"], (0.6, 0.6, 0.6)))
    return Substance(**t)


def _robot(ctx: _Ctx, d: Any, where: str) -> RobotStart:
    t = ctx.table(d, where, {"name": _name, "position": _vec(2), "yaw_deg": _YAW},
                  required=("name", "position"))
    return RobotStart(**t)


def _physics(ctx: _Ctx, d: Any, where: str) -> PhysicsParams:
    t = ctx.table(d, where, {
        "timestep": _number(1e-4, 0.05), "substeps": _integer(1, 1000),
        "solver_iterations": _integer(1, 500), "settle_substeps": _integer(0, 10000),
        "gravity": _number(0.0, 100.0), "cone_friction": _bool,
        "foot_contact": _one_of("bullet", "anchor"), "h_fault": _one_of("free", "no_traction"),
    })
    return PhysicsParams(**t)


def _food(ctx: _Ctx, d: Any, where: str) -> Food:
    def items(c: _Ctx, v: Any, w: str) -> tuple:
        if not isinstance(v, list) or not v:
            c.fail(w, "a non-empty list of [x, y] positions", v)
        return tuple(_vec(2)(c, x, f"{w}[{i}]") for i, x in enumerate(v))

    t = ctx.table(d, where, {
        "items": items, "radius": _number(0.0, 2.0, lo_open=True),
        "respawn": _one_of("random", "same", "never"), "region": _vec(4),
        "respawn_delay_ticks": _integer(0, 1_000_000), "clearance": _number(0.0, 10.0),
        "colour": _colour,
    }, required=("items",))
    region = t.get("region")
    if region is not None:
        if not region[0] < region[1]:
            ctx.fail(f"{where}.region", "[xmin, xmax, ymin, ymax] with xmin < xmax", list(region))
        if not region[2] < region[3]:
            ctx.fail(f"{where}.region", "[xmin, xmax, ymin, ymax] with ymin < ymax", list(region))
    elif t.get("respawn", "random") == "random":
        raise WorldFileError(f"{ctx.source}: {where}.region: missing, expected [xmin, xmax, ymin, ymax] "
                             'for respawn = "random" (the default)')
    return Food(**t)


def _region(ctx: _Ctx, v: Any, where: str) -> tuple[float, float, float, float]:
    region = _vec(4)(ctx, v, where)
    if not region[0] < region[1]:
        ctx.fail(where, "[xmin, xmax, ymin, ymax] with xmin < xmax", list(region))
    if not region[2] < region[3]:
        ctx.fail(where, "[xmin, xmax, ymin, ymax] with ymin < ymax", list(region))
    return region


def _room(ctx: _Ctx, d: Any, where: str) -> Room:
    return Room(**ctx.table(d, where, {"name": _name, "region": _region}, required=("name", "region")))


def _gap(region: tuple[float, float, float, float], x: float, y: float) -> float:
    """Horizontal distance (m) from (x, y) to the closed rectangle ``region`` (0 inside)."""
    x0, x1, y0, y1 = region
    return math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1))


def _doorway(ctx: _Ctx, d: Any, where: str, rooms: tuple[Room, ...]) -> Doorway:
    def pair(c: _Ctx, v: Any, w: str) -> tuple[str, str]:
        if not isinstance(v, list) or len(v) != 2:
            c.fail(w, "a list of 2 room names", v)
        return tuple(_name(c, n, f"{w}[{i}]") for i, n in enumerate(v))

    t = ctx.table(d, where, {"center": _vec(2), "rooms": pair}, required=("center", "rooms"))
    names = [r.name for r in rooms]
    for i, n in enumerate(t["rooms"]):
        if n not in names:
            ctx.fail(f"{where}.rooms[{i}]", "the name of a room of [[rooms]] (" + ", ".join(names) + ")", n)
    if t["rooms"][0] == t["rooms"][1]:
        ctx.fail(f"{where}.rooms", "two different rooms", list(t["rooms"]))
    ends = tuple(names.index(n) for n in t["rooms"])
    x, y = t["center"]
    for i in ends:
        if _gap(rooms[i].region, x, y) > DOORWAY_REACH:
            ctx.fail(f"{where}.center", f"a point within {DOORWAY_REACH} m of both rooms' regions "
                     f"({rooms[i].name}: {list(rooms[i].region)})", [x, y])
    x0, x1, y0, y1 = rooms[ends[0]].region  # across the edge of the first room it lies on
    edges = {(1.0, 0.0): abs(x - x1), (-1.0, 0.0): abs(x - x0), (0.0, 1.0): abs(y - y1), (0.0, -1.0): abs(y - y0)}
    return Doorway(center=t["center"], rooms=ends, axis=min(edges, key=edges.get))


def _falls(ctx: _Ctx, d: Any, where: str) -> Falls:
    return Falls(**ctx.table(d, where, {"reset_after_ticks": _integer(1, 1_000_000)}))


def _ground(ctx: _Ctx, d: Any, where: str) -> Ground:
    return Ground(**ctx.table(d, where, {"enabled": _bool, "friction": _FRICTION}))


def parse_world(data: dict, source: str = "<world>") -> WorldSpec:
    """Build a :class:`WorldSpec` from the parsed TOML ``data``; ``source`` names it in errors."""
    ctx = _Ctx(source)
    t = ctx.table(data, "", {
        "name": _name, "description": _text,
        "floor_z": _Z, "robot_spacing": _number(0.5, 1000.0),
        "ground": _ground, "physics": _physics,
        "ramps": lambda c, v, k: _list_of(c, v, k, _ramp),
        "plateaus": lambda c, v, k: _list_of(c, v, k, _plateau),
        "cliffs": lambda c, v, k: _list_of(c, v, k, _cliff),
        "walls": lambda c, v, k: _list_of(c, v, k, _wall),
        "substances": lambda c, v, k: _list_of(c, v, k, _substance),
        "robots": lambda c, v, k: _list_of(c, v, k, _robot),
        "food": _food, "falls": _falls,
        "rooms": lambda c, v, k: _list_of(c, v, k, _room),
        "doorways": lambda c, v, k: v,                   # below: they name rooms
    })
    names = [r.name for r in t.get("robots", ())]
    for i, n in enumerate(names):
        if n in names[:i]:
            ctx.fail(f"robots[{i}].name", "a robot name not used before", n)
    rooms = t.get("rooms", ())
    names = [r.name for r in rooms]
    for i, n in enumerate(names):
        if n in names[:i]:
            ctx.fail(f"rooms[{i}].name", "a room name not used before", n)
    if "doorways" in t:
        if not rooms and t["doorways"]:
            raise WorldFileError(f"{source}: rooms: missing, expected [[rooms]] for the [[doorways]] to join")
        t["doorways"] = _list_of(ctx, t["doorways"], "doorways", lambda c, d, w: _doorway(c, d, w, rooms))
    return WorldSpec(source=source, **t)


def load_world_file(path: str | Path) -> WorldSpec:
    """Read a TOML world file; raises :class:`WorldFileError` (naming the file) if invalid."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise WorldFileError(f"{path}: cannot read the world file: {exc.strerror or exc}") from exc
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise WorldFileError(f"{path}: expected UTF-8 TOML text: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise WorldFileError(f"{path}: expected valid TOML: {exc}") from exc
    return parse_world(data, source=str(path))


def bundled_world(name: str) -> Path:
    """Path of a world file shipped with the package (``"flat"``, ``"landscape"``, ``"forage"``,
    ``"rooms"``)."""
    return Path(__file__).with_name(f"{name}.toml")


__all__ = [
    "CLIFF_MIN_HEIGHT", "DOORWAY_REACH", "NO_ROOM", "SUBSTANCE_DEFAULTS", "WorldFileError", "PhysicsParams",
    "Ground", "Ramp", "Plateau", "Wall", "Substance", "Food", "Falls", "Room", "Doorway", "RobotStart",
    "WorldSpec", "parse_world",
    "load_world_file", "bundled_world",
]

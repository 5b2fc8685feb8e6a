"""A robot's world readings of one tick, as a typed structure: what a level's
``inputs.sense`` is.

The world produces them as a plain map (the ``readings`` of a ``sense``
message; keys and their measurement in ``world/sensors.py``). The level's
stepper (``dacs_bus.stepper``) turns that map into :class:`Readings` once per
tick with :meth:`Readings.from_wire`, which checks every field: a reading
missing, of the wrong type or shape is a :class:`ReadingsError`, and the
tick's sense is rejected like any malformed message (the level holds).

Units: forces in N, lengths in m, angles in rad, work in J. Legs are indexed
0 front right, 1 front left, 2 rear left, 3 rear right; a leg's pair is
(vertical, horizontal) actuator.

Readings are frozen; a test makes its own with keywords (every field has a
default: a body at rest that senses nothing) and ``dataclasses.replace``::

    Readings(motion=Motion(forward=0.01), belly_contact=True)

"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, NamedTuple

from .codec import CodecError, plain_value

LEGS = 4
Pair = tuple  # (vertical, horizontal)


class ReadingsError(CodecError):
    """A readings map that does not hold valid readings."""


class Motion(NamedTuple):
    """The body's motion over the tick, in the heading frame at the tick's start."""

    forward: float = 0.0  #: m along the heading (> 0 forward)
    lateral: float = 0.0  #: m across it (> 0 to the left)
    yaw: float = 0.0  #: rad of heading change (> 0 counter-clockwise, a left turn)


class Pose(NamedTuple):
    """The body's pose at the end of the tick, in the world frame."""

    x: float = 0.0  #: m
    y: float = 0.0  #: m
    z: float = 0.0  #: m
    roll: float = 0.0  #: rad
    pitch: float = 0.0  #: rad
    yaw: float = 0.0  #: rad


_ZERO_PAIRS = ((0.0, 0.0),) * LEGS


@dataclass(frozen=True)
class Readings:
    """One robot's readings at the end of a tick (``world/sensors.py`` says how each is measured)."""

    #: per leg (f_v, f_h), N: the ground's force on the foot in the body frame; f_v > 0 loaded,
    #: f_h > 0 pushed forward
    force: tuple[Pair, ...] = _ZERO_PAIRS
    #: per leg (f_v, f_h) quantized (Eq. 13): -1, 0 or +1
    force_q: tuple[Pair, ...] = ((0, 0),) * LEGS
    #: per leg (l_v, l_h), m: actuator position from its stroke centre; l_v > 0 extended (foot
    #: down), l_h > 0 toward the front
    pos: tuple[Pair, ...] = _ZERO_PAIRS
    #: per leg (l_v, l_h) quantized (Eq. 14): +1 if l >= 0, else -1
    pos_q: tuple[Pair, ...] = ((1, 1),) * LEGS
    #: N: the normal forces on the body's underside
    belly_force: float = 0.0
    #: the underside touches the ground (or anything)
    belly_contact: bool = False
    #: m, m, rad: the tick's motion (:class:`Motion`)
    motion: Motion = Motion()
    #: m, rad: the pose at the end of the tick (:class:`Pose`)
    pose: Pose = Pose()
    #: J: the actuators' work over the tick
    work: float = 0.0
    #: the substance region under the body centre ("ground" outside any)
    substance: str = "ground"
    #: any part of the robot touches a wall
    wall_contact: bool = False
    #: no terrain within reach below a point ahead of the body
    cliff_ahead: bool = False
    #: the body dropped below the terrain it stood on (until a reset)
    fallen: bool = False
    #: the disabled actuators: (leg, "v" | "h")
    faults: tuple[tuple[int, str], ...] = ()
    #: the robot was put back to its start this tick (the transition into it is no move)
    reset: bool = False
    # navigation readings (worlds with food; optional on the wire)
    #: rad: bearing of the nearest present food item from the heading (> 0 to the left)
    food_bearing: float = 0.0
    #: m: horizontal distance to the nearest present food item, -1 when there is none
    food_distance: float = -1.0
    #: food items eaten this tick
    food_eaten: int = 0
    #: food items eaten since the start
    food_eaten_total: int = 0
    #: the robot fell this tick
    fell: bool = False
    #: falls since the start
    falls_total: int = 0
    # per food item readings (worlds with food; optional on the wire; for levels that tell
    # items apart, such as a collective's patches)
    #: per item of the world file, in its order: (bearing rad, distance m, present) to its
    #: place (where it lies, or where it was eaten)
    food_items: tuple[tuple[float, float, bool], ...] = ()
    #: the items (indices) this robot ate this tick
    food_eaten_items: tuple[int, ...] = ()
    # room readings (worlds with rooms; optional on the wire; for a level that plans a way
    # through doorways, the smell going straight through walls)
    #: the room (index, world file order) holding the body centre, -1 in none
    room: int = -1
    #: per doorway of the world file, in its order: (bearing rad, distance m, room a, room b):
    #: its beacon (just past it, on the far side from the body) from the heading (> 0 to the
    #: left) and the two rooms it joins
    doorways: tuple[tuple[float, float, int, int], ...] = ()
    #: the room holding the nearest present food item (``food_distance``'s), -1 when none is
    #: present or it lies in no room
    food_room: int = -1
    #: readings this version does not know (a newer world's), passed on as they came
    extra: Mapping[str, Any] = field(default_factory=dict)

    # --- wire form

    @classmethod
    def from_wire(cls, d: Mapping[str, Any]) -> "Readings":
        """The readings of a ``sense`` message's map; :class:`ReadingsError` when invalid."""
        if not isinstance(d, Mapping):
            raise ReadingsError(f"readings: expected a map, got {type(d).__name__}")
        missing = [k for k in REQUIRED if k not in d]
        if missing:
            raise ReadingsError(f"readings: missing field(s) {missing}")
        kw = dict(_DEFAULTS)
        extra = {}
        for k, v in d.items():
            conv = _FROM_WIRE.get(k)
            if conv is None:
                if type(k) is not str:
                    raise ReadingsError(f"readings: field names must be str, got {k!r}")
                extra[k] = _extra(v, k)
            else:
                kw[k] = conv(v, k)
        kw["extra"] = extra
        r = object.__new__(cls)  # the fields are checked: no __init__ (a frozen one is slow)
        r.__dict__.update(kw)
        return r

    def to_wire(self) -> dict:
        """The map a ``sense`` message carries (lists, plain values); ``from_wire``'s inverse."""
        d = {
            "force": [list(p) for p in self.force],
            "force_q": [list(p) for p in self.force_q],
            "pos": [list(p) for p in self.pos],
            "pos_q": [list(p) for p in self.pos_q],
            "belly_force": self.belly_force,
            "belly_contact": self.belly_contact,
            "motion": [self.motion.forward, self.motion.lateral, self.motion.yaw],
            "pose": [self.pose.x, self.pose.y, self.pose.z, self.pose.roll, self.pose.pitch, self.pose.yaw],
            "work": self.work,
            "substance": self.substance,
            "wall_contact": self.wall_contact,
            "cliff_ahead": self.cliff_ahead,
            "fallen": self.fallen,
            "faults": [[leg, d] for leg, d in self.faults],
            "reset": self.reset,
        }
        for k in NAVIGATION:
            d[k] = getattr(self, k)
        if self.food_items or self.food_eaten_items:
            d["food_items"] = [[b, dist, ok] for b, dist, ok in self.food_items]
            d["food_eaten_items"] = list(self.food_eaten_items)
        if self.room != -1 or self.doorways or self.food_room != -1:  # else: their defaults
            d["room"] = self.room
            d["doorways"] = [list(dw) for dw in self.doorways]
            d["food_room"] = self.food_room
        d.update(self.extra)
        return d


# --- converters of the wire values: each returns the typed value or raises ReadingsError


def _extra(v: Any, name: str) -> Any:
    """A field this version does not know (a newer world's): passed on if a plain value."""
    try:
        return plain_value(v, name)
    except CodecError as e:
        raise ReadingsError(f"readings {e}") from None


def _num(v: Any, name: str) -> float:
    t = type(v)
    if t is float:
        if v - v == 0.0:  # finite (inf - inf and nan - nan are nan)
            return v
    elif t is int:
        return float(v)
    raise ReadingsError(f"readings field {name!r}: expected a finite number, got {v!r}")


def _count(v: Any, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ReadingsError(f"readings field {name!r}: expected an integer >= 0, got {v!r}")
    return v


def _flag(v: Any, name: str) -> bool:
    if type(v) is not bool:
        raise ReadingsError(f"readings field {name!r}: expected true or false, got {v!r}")
    return v


def _text(v: Any, name: str) -> str:
    if type(v) is not str:
        raise ReadingsError(f"readings field {name!r}: expected a string, got {v!r}")
    return v


def _numbers(v: Any, n: int, name: str, what: str) -> list[float]:
    if type(v) in (list, tuple) and len(v) == n:
        out = [x if type(x) is float else float(x) if type(x) is int else None for x in v]
        if None not in out and all(x - x == 0.0 for x in out):
            return out
    raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")


def _leg_pairs(v: Any, name: str) -> tuple[Pair, ...]:
    what = f"{LEGS} pairs of numbers (one per leg)"
    if type(v) in (list, tuple) and len(v) == LEGS:
        out = []
        for p in v:
            if type(p) not in (list, tuple) or len(p) != 2:
                break
            a, b = p
            if type(a) is not float:
                a = float(a) if type(a) is int else math.nan
            if type(b) is not float:
                b = float(b) if type(b) is int else math.nan
            if a - a != 0.0 or b - b != 0.0:
                break
            out.append((a, b))
        else:
            return tuple(out)
    raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")


def _levels(allowed: tuple[int, ...]):
    what = f"{LEGS} pairs of {' / '.join(map(str, allowed))} (one per leg)"

    def conv(v: Any, name: str) -> tuple[Pair, ...]:
        if type(v) in (list, tuple) and len(v) == LEGS:
            out = []
            for p in v:
                if type(p) not in (list, tuple) or len(p) != 2:
                    break
                a, b = p
                if type(a) is not int or type(b) is not int or a not in allowed or b not in allowed:
                    break
                out.append((a, b))
            else:
                return tuple(out)
        raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")

    return conv


def _motion(v: Any, name: str) -> Motion:
    return Motion._make(_numbers(v, 3, name, "[forward m, lateral m, yaw rad]"))


def _pose(v: Any, name: str) -> Pose:
    return Pose._make(_numbers(v, 6, name, "[x, y, z, roll, pitch, yaw] (m, rad)"))


def _food_items(v: Any, name: str) -> tuple[tuple[float, float, bool], ...]:
    what = "[[bearing rad, distance m >= 0, present true|false], ...] (one per food item)"
    if type(v) in (list, tuple):
        out = []
        for it in v:
            if type(it) not in (list, tuple) or len(it) != 3 or type(it[2]) is not bool:
                break
            b, d = _numbers(it[:2], 2, name, what)
            if d < 0:
                break
            out.append((b, d, it[2]))
        else:
            return tuple(out)
    raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")


def _item_indices(v: Any, name: str) -> tuple[int, ...]:
    if type(v) in (list, tuple) and all(type(i) is int and i >= 0 for i in v):
        return tuple(v)
    raise ReadingsError(f"readings field {name!r}: expected a list of food item indices (integers >= 0), got {v!r}")


def _room(v: Any, name: str) -> int:
    if type(v) is int and v >= -1:
        return v
    raise ReadingsError(f"readings field {name!r}: expected a room index (an integer >= 0) or -1 (none), got {v!r}")


def _doorways(v: Any, name: str) -> tuple[tuple[float, float, int, int], ...]:
    what = "[[bearing rad, distance m >= 0, room a, room b], ...] (one per doorway; rooms: two indices >= 0)"
    if type(v) in (list, tuple):
        out = []
        for it in v:
            if type(it) not in (list, tuple) or len(it) != 4:
                break
            b, d, ra, rb = it
            if type(b) is not float:
                b = float(b) if type(b) is int else math.nan
            if type(d) is not float:
                d = float(d) if type(d) is int else math.nan
            if (b - b != 0.0 or not 0.0 <= d < math.inf or type(ra) is not int or type(rb) is not int
                    or ra < 0 or rb < 0 or ra == rb):
                break
            out.append((b, d, ra, rb))
        else:
            return tuple(out)
    raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")


def _faults(v: Any, name: str) -> tuple[tuple[int, str], ...]:
    what = '[[leg 0..3, "v" | "h"], ...]'
    if type(v) not in (list, tuple):
        raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")
    out = []
    for f in v:
        if (type(f) not in (list, tuple) or len(f) != 2 or type(f[0]) is not int or not 0 <= f[0] < LEGS
                or f[1] not in ("v", "h")):
            raise ReadingsError(f"readings field {name!r}: expected {what}, got {v!r}")
        out.append((f[0], f[1]))
    return tuple(out)


_FROM_WIRE = {
    "force": _leg_pairs,
    "force_q": _levels((-1, 0, 1)),
    "pos": _leg_pairs,
    "pos_q": _levels((-1, 1)),
    "belly_force": _num,
    "belly_contact": _flag,
    "motion": _motion,
    "pose": _pose,
    "work": _num,
    "substance": _text,
    "wall_contact": _flag,
    "cliff_ahead": _flag,
    "fallen": _flag,
    "faults": _faults,
    "reset": _flag,
    "food_bearing": _num,
    "food_distance": _num,
    "food_eaten": _count,
    "food_eaten_total": _count,
    "fell": _flag,
    "falls_total": _count,
    "food_items": _food_items,
    "food_eaten_items": _item_indices,
    "room": _room,
    "doorways": _doorways,
    "food_room": _room,
}
#: what every world sends; the others are optional (their defaults when absent)
REQUIRED = ("force", "force_q", "pos", "pos_q", "belly_force", "belly_contact", "motion", "pose", "work",
            "substance", "wall_contact", "cliff_ahead", "fallen", "faults")
NAVIGATION = ("food_bearing", "food_distance", "food_eaten", "food_eaten_total", "fell", "falls_total")
#: what a world with rooms sends (to_wire: when any differs from its default)
ROOMS = ("room", "doorways", "food_room")
assert set(_FROM_WIRE) == {f.name for f in fields(Readings)} - {"extra"}
_DEFAULTS = {f.name: f.default for f in fields(Readings) if f.name != "extra"}

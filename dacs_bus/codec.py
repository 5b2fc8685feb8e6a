"""Typed bus messages, serialized with msgpack and validated on decode.

Every message is a msgpack map ``{"v": SCHEMA_VERSION, "t": <type>, "tick": n,
...fields}``.  :func:`decode` never raises anything but :class:`CodecError`,
whatever bytes it is given, so a service can reject, count and go on.

On the bus every sample also carries a Zenoh encoding that names it
(:func:`encoding_of`): ``application/msgpack;dacs/<type>/v<SCHEMA_VERSION>``,
e.g. ``application/msgpack;dacs/sense/v1``, so a stock client knows how to
decode it; queryable replies are ``dacs/health/v1``, ``dacs/policy/v1`` and
``dacs/error/v1``. Which type a key carries follows from its topic
(:func:`encoding_for_key`).
"""
from __future__ import annotations

import functools
import math
from dataclasses import MISSING as _MISSING, dataclass, field, fields
from typing import Any, ClassVar

import msgpack

SCHEMA_VERSION = 1
MIME = "application/msgpack"
MAX_PAYLOAD = 1 << 20  # 1 MiB: nothing of ours is larger; refuse before unpacking


class CodecError(ValueError):
    """A payload that is not a valid dacs message."""


# --- field validators: each returns the (normalised) value or raises CodecError


def _int(v: Any, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise CodecError(f"field {name!r}: expected int, got {type(v).__name__}")
    return v


def _tick(v: Any, name: str) -> int:
    v = _int(v, name)
    if v < 0:
        raise CodecError(f"field {name!r}: expected tick >= 0, got {v}")
    return v


def _float(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CodecError(f"field {name!r}: expected number, got {type(v).__name__}")
    v = float(v)
    if not math.isfinite(v):
        raise CodecError(f"field {name!r}: expected a finite number, got {v}")
    return v


def _bool(v: Any, name: str) -> bool:
    if not isinstance(v, bool):
        raise CodecError(f"field {name!r}: expected bool, got {type(v).__name__}")
    return v


def _str(v: Any, name: str) -> str:
    if not isinstance(v, str):
        raise CodecError(f"field {name!r}: expected str, got {type(v).__name__}")
    return v


def _int_list(v: Any, name: str) -> list[int]:
    if not isinstance(v, (list, tuple)):
        raise CodecError(f"field {name!r}: expected list of int, got {type(v).__name__}")
    return [_int(x, f"{name}[{i}]") for i, x in enumerate(v)]


_ATOMS = (int, str, bool, type(None))
_isfinite = math.isfinite


def _ok(v: Any, depth: int = 0) -> bool:
    """Fast check (no copy, no names): runs on every ``sense`` of every tick.
    A list nested in a list or map (the bulk of a sense: per-leg pairs) is
    checked in the same frame, without a call per inner list."""
    t = type(v)
    if t is float:
        return _isfinite(v)
    if t in _ATOMS:
        return True
    if depth > 8:
        return False
    if t is list:
        items = v
    elif t is dict:
        for k in v:
            if type(k) is not str:
                return False
        items = v.values()
    else:
        return False
    for x in items:
        tx = type(x)
        if tx is float:
            if not _isfinite(x):
                return False
        elif tx in _ATOMS:
            continue
        elif tx is list and depth < 8:
            for y in x:
                ty = type(y)
                if ty is float:
                    if not _isfinite(y):
                        return False
                elif ty not in _ATOMS and not _ok(y, depth + 2):
                    return False
        elif not _ok(x, depth + 1):
            return False
    return True


def _why(v: Any, name: str, depth: int = 0) -> str | None:
    """Slow path of :func:`_ok`: where and why a value is not plain."""
    t = type(v)
    if t is float:
        return None if math.isfinite(v) else f"field {name!r}: non-finite number"
    if t in _ATOMS:
        return None
    if depth > 8:
        return f"field {name!r}: nested too deep"
    items = enumerate(v) if t is list else v.items() if t is dict else None
    if items is None:
        return f"field {name!r}: unsupported value of type {t.__name__}"
    for k, x in items:
        if t is dict and type(k) is not str:
            return f"field {name!r}: map keys must be str"
        why = _why(x, f"{name}[{k}]" if t is list else f"{name}.{k}", depth + 1)
        if why:
            return why
    return None


def plain_value(v: Any, name: str) -> Any:
    """A JSON-like value: numbers, bools, str, None, lists and str-keyed maps."""
    if type(v) is tuple:
        v = list(v)
    if not _ok(v):
        raise CodecError(_why(v, name) or f"field {name!r}: not a plain value")
    return v


def _bool_list(v: Any, name: str) -> list[bool]:
    if not isinstance(v, (list, tuple)):
        raise CodecError(f"field {name!r}: expected list of bool, got {type(v).__name__}")
    return [_bool(x, f"{name}[{i}]") for i, x in enumerate(v)]


def _float_list(v: Any, name: str) -> list[float]:
    if not isinstance(v, (list, tuple)):
        raise CodecError(f"field {name!r}: expected list of numbers, got {type(v).__name__}")
    return [_float(x, f"{name}[{i}]") for i, x in enumerate(v)]


def _pair_list(v: Any, name: str) -> list[list[float]]:
    if not isinstance(v, (list, tuple)):
        raise CodecError(f"field {name!r}: expected list of [number, number], got {type(v).__name__}")
    out = []
    for i, p in enumerate(v):
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise CodecError(f"field {name}[{i}]: expected [number, number], got {p!r}")
        out.append([_float(p[0], f"{name}[{i}][0]"), _float(p[1], f"{name}[{i}][1]")])
    return out


def _fields(v: Any, name: str) -> dict:
    """A map of named fields whose values the reader checks (a sense's readings: once, by
    :meth:`dacs_bus.readings.Readings.from_wire`, where a level reads them)."""
    if type(v) is not dict:
        raise CodecError(f"field {name!r}: expected map, got {type(v).__name__}")
    for k in v:
        if type(k) is not str:
            raise CodecError(f"field {name!r}: map keys must be str")
    return v


def _map(v: Any, name: str) -> dict:
    if not isinstance(v, dict):
        raise CodecError(f"field {name!r}: expected map, got {type(v).__name__}")
    return plain_value(v, name)


_VALIDATORS = {
    "int": _int,
    "tick": _tick,
    "float": _float,
    "bool": _bool,
    "str": _str,
    "ints": _int_list,
    "bools": _bool_list,
    "floats": _float_list,
    "pairs": _pair_list,
    "map": _map,
    "fields": _fields,
    "any": plain_value,
}

_REGISTRY: dict[str, type["Message"]] = {}


def message(type_name: str):
    """Class decorator: register a dataclass as a bus message type."""

    def wrap(cls):
        cls.TYPE = type_name
        _REGISTRY[type_name] = cls
        return cls

    return wrap


@dataclass(frozen=True)
class Message:
    """Base of all messages. Subclasses declare ``SPEC``: field -> validator name."""

    TYPE: ClassVar[str] = ""
    SPEC: ClassVar[dict[str, str]] = {}
    tick: int


@message("sense")
@dataclass(frozen=True)
class Sense(Message):
    """The world's sensor readings of one robot after a tick (see world/ for units).
    ``readings`` is checked here only as a map of named fields: its values are checked
    once, where they are read (:meth:`dacs_bus.readings.Readings.from_wire`, which a
    level's stepper calls once per tick), not twice on the critical path."""

    SPEC: ClassVar = {"tick": "tick", "robot": "str", "phase": "int", "readings": "fields", "resend": "bool"}
    robot: str
    phase: int
    readings: dict
    resend: bool = False


@message("act")
@dataclass(frozen=True)
class Act(Message):
    """The lowest level's actuator action for tick ``tick``: one index per leg."""

    SPEC: ClassVar = {"tick": "tick", "robot": "str", "action": "ints"}
    robot: str
    action: list


@message("cmd")
@dataclass(frozen=True)
class Cmd(Message):
    """What the level above decided at tick ``tick``: ``command``, in force for the
    level below from tick ``tick + 1`` on, and its judgement of the below's
    transition into ``tick``: goal reinforcement ``r_g`` (Eq. 15) and verdict
    ``performed``. ``verdicts`` (optional) judges that same transition for
    *every* command it could have given, so the level below can learn all its
    evaluation functions from each transition (see ``dacs_bus.plugin``); so do,
    per command (optional), ``goals``, that transition's r_g, and ``potentials``,
    the judge's shaping potential [Phi before, Phi after] of it."""

    SPEC: ClassVar = {"tick": "tick", "command": "int", "r_g": "float", "performed": "bool", "verdicts": "bools",
                      "goals": "floats", "potentials": "pairs"}
    command: int
    r_g: float
    performed: bool
    verdicts: list = field(default_factory=list)
    goals: list = field(default_factory=list)
    potentials: list = field(default_factory=list)


@message("report")
@dataclass(frozen=True)
class Report(Message):
    """A level's cost for its transition into tick ``tick`` (r_e of the level above)."""

    SPEC: ClassVar = {"tick": "tick", "cost": "float"}
    cost: float


@message("fault")
@dataclass(frozen=True)
class Fault(Message):
    """Disable (``disabled=True``) or restore one actuator: ``direction`` is 'v' or 'h'."""

    SPEC: ClassVar = {"tick": "tick", "leg": "int", "direction": "str", "disabled": "bool"}
    leg: int
    direction: str
    disabled: bool

    def __post_init__(self):
        if not 0 <= self.leg <= 3:
            raise CodecError(f"field 'leg': expected 0..3, got {self.leg}")
        if self.direction not in ("v", "h"):
            raise CodecError(f"field 'direction': expected 'v' or 'h', got {self.direction!r}")


@message("reset")
@dataclass(frozen=True)
class Reset(Message):
    SPEC: ClassVar = {"tick": "tick"}


@message("telemetry")
@dataclass(frozen=True)
class Telemetry(Message):
    SPEC: ClassVar = {"tick": "tick", "data": "map"}
    data: dict


@message("share")
@dataclass(frozen=True)
class Share(Message):
    """What ``robot``'s level learned since its last exchange, published at the end of
    tick ``tick`` (``services.abm.sharing``): segments ``[faults, delta]``, checked by
    the learner that merges them."""

    SPEC: ClassVar = {"tick": "tick", "robot": "str", "segments": "any"}
    robot: str
    segments: list


@message("done")
@dataclass(frozen=True)
class Done(Message):
    """The world ran its last tick; ``status`` 0 means success."""

    SPEC: ClassVar = {"tick": "tick", "status": "int"}
    status: int = 0


def encode(msg: Message) -> bytes:
    cls = type(msg)
    names = _NAMES.get(cls) or _names(cls)
    body = {"v": SCHEMA_VERSION, "t": cls.TYPE}
    for name in names:
        body[name] = getattr(msg, name)
    return _packb(body, use_bin_type=True)


_NAMES: dict[type, tuple[str, ...]] = {}
_PLANS: dict[type, tuple[tuple, frozenset]] = {}
_packb, _unpackb = msgpack.packb, msgpack.unpackb


def _names(cls: type[Message]) -> tuple[str, ...]:
    _NAMES[cls] = names = tuple(p[0] for p in _plan(cls)[0])
    return names


@functools.cache
def _plan(cls: type[Message]) -> tuple[tuple, frozenset]:
    """Per message type: (field, validator, required) and the allowed keys."""
    plan = tuple((f.name, _VALIDATORS[cls.SPEC[f.name]], f.default is _MISSING and f.default_factory is _MISSING)
                 for f in fields(cls))
    _PLANS[cls] = res = (plan, frozenset({"v", "t"} | {p[0] for p in plan}))
    return res


def decode(data: bytes | bytearray | memoryview, expect: type[Message] | None = None) -> Message:
    """Decode and validate; raise :class:`CodecError` on anything malformed."""
    if type(data) is not bytes:
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise CodecError(f"payload must be bytes, got {type(data).__name__}")
        data = bytes(data)
    if len(data) > MAX_PAYLOAD:
        raise CodecError(f"payload of {len(data)} bytes exceeds {MAX_PAYLOAD}")
    try:
        body = _unpackb(data, raw=False, strict_map_key=True)
    except Exception as e:  # msgpack raises a zoo of exception types
        raise CodecError(f"not msgpack: {type(e).__name__}: {e}") from None
    if type(body) is not dict:
        raise CodecError(f"message must be a map, got {type(body).__name__}")
    v = body.get("v")
    if v != SCHEMA_VERSION:
        raise CodecError(f"schema version {v!r} not supported (expected {SCHEMA_VERSION})")
    t = body.get("t")
    cls = _REGISTRY.get(t) if type(t) is str else None
    if cls is None:
        raise CodecError(f"unknown message type {t!r}")
    if expect is not None and cls is not expect:
        raise CodecError(f"expected a {expect.TYPE!r} message, got {t!r}")
    plan, allowed = _PLANS.get(cls) or _plan(cls)
    kwargs = {}
    for name, check, required in plan:
        if name in body:
            kwargs[name] = check(body[name], name)
        elif required:
            raise CodecError(f"{t}: missing field {name!r}")
    if len(body) > len(kwargs) + 2 and not body.keys() <= allowed:
        raise CodecError(f"{t}: unknown field(s) {sorted(set(body) - allowed)}")
    try:
        return cls(**kwargs)
    except CodecError:
        raise
    except Exception as e:
        raise CodecError(f"{t}: {e}") from None


# --- the encodings that name a payload on the bus (Zenoh ``encoding``: MIME;schema)

#: what each key topic of ``dacs_bus.keys`` carries (queryables: their reply maps)
TOPIC_SCHEMA = {"sense": "sense", "act": "act", "cmd": "cmd", "report": "report", "fault": "fault",
                "reset": "reset", "telemetry": "telemetry", "done": "done", "health": "health",
                "policy": "policy", "share": "share"}


def message_class(type_name: str) -> type[Message] | None:
    """The registered message dataclass of a type name (None for an unknown one)."""
    return _REGISTRY.get(type_name)


def schema_of(type_name: str, version: int = SCHEMA_VERSION) -> str:
    """The schema naming a dacs payload: ``dacs/<type>/v<version>``."""
    return f"dacs/{type_name}/v{version}"


def encoding_of(type_name: str) -> str:
    """The Zenoh encoding string of a dacs payload, e.g. ``application/msgpack;dacs/sense/v1``."""
    return f"{MIME};{schema_of(type_name)}"


def encoding_for_key(key: str) -> str | None:
    """The encoding of what a dacs key carries (by its last chunk), None outside the scheme."""
    topic = str(key).rpartition("/")[2]
    t = TOPIC_SCHEMA.get(topic)
    return None if t is None or not str(key).startswith("dacs/") else encoding_of(t)


def parse_encoding(encoding: str) -> tuple[str, str | None, int | None]:
    """``"application/msgpack;dacs/sense/v1"`` -> (mime, type, version); (mime, None, None)
    for a schema that is not a dacs one."""
    mime, _, schema = str(encoding).partition(";")
    parts = schema.split("/")
    if len(parts) == 3 and parts[0] == "dacs" and parts[2][:1] == "v" and parts[2][1:].isdigit():
        return mime, parts[1], int(parts[2][1:])
    return mime, None, None

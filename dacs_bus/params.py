"""Declared, typed parameters: one frozen dataclass per group of knobs.

A plugin or learner declares its parameters once, as a frozen dataclass whose
fields carry their default, their help and their range (:func:`param`).
:func:`parse` builds it from a deployment file's table, checking unknown
keys, types, ranges and choices, with errors that name the field
(``learner.gamma: expected a number in [0, 1], got 1.5``); the deployment
loader prefixes the file and the level. :func:`describe` lists them (``dacs
params PLUGIN``). A nested dataclass field is a sub-table (``learner = {...}``).
"""
from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar

T = TypeVar("T")


def param(default: Any, help: str = "", *, ge: float | None = None, le: float | None = None,
          gt: float | None = None, choices: tuple | None = None) -> Any:
    """A dataclass field with its help text and its admissible range or choices."""
    meta = {"help": help, "ge": ge, "le": le, "gt": gt, "choices": choices}
    if isinstance(default, (dict, list)) or dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda d=default: _copy(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(d):
    if dataclasses.is_dataclass(d):
        return d
    return type(d)(d)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _range_text(m: Mapping) -> str:
    lo = m.get("ge") if m.get("ge") is not None else m.get("gt")
    hi = m.get("le")
    if lo is not None and hi is not None:
        return f" in {'[' if m.get('ge') is not None else '('}{lo}, {hi}]"
    if lo is not None:
        return f" {'>=' if m.get('ge') is not None else '>'} {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""


def _check(name: str, tp: Any, v: Any, meta: Mapping) -> Any:
    """``v`` converted to ``tp`` (int -> float only), or ValueError naming ``name``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return None
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1:
            return _check(name, rest[0], v, meta)
    if dataclasses.is_dataclass(tp):
        if isinstance(v, tp):
            return v
        if not isinstance(v, Mapping):
            raise ValueError(f"{name}: expected a table of {sorted(f.name for f in dataclasses.fields(tp))}, got {v!r}")
        return parse(tp, v, prefix=f"{name}.")
    choices = meta.get("choices") or (args if origin is Literal else None)
    if choices is not None and origin is Literal:
        if v not in choices:
            raise ValueError(f"{name}: expected one of {list(choices)}, got {v!r}")
        return v
    if tp is bool:
        if not isinstance(v, bool):
            raise ValueError(f"{name}: expected true or false, got {v!r}")
        return v
    if tp in (int, float):
        if not _is_number(v) or (tp is int and not isinstance(v, int)):
            what = "an int" if tp is int else "a number"
            raise ValueError(f"{name}: expected {what}{_range_text(meta)}, got {v!r}")
        v = tp(v)
        ge, le, gt = meta.get("ge"), meta.get("le"), meta.get("gt")
        if (ge is not None and v < ge) or (le is not None and v > le) or (gt is not None and v <= gt):
            what = "an int" if tp is int else "a number"
            raise ValueError(f"{name}: expected {what}{_range_text(meta)}, got {v!r}")
        return v
    if tp is str:
        if not isinstance(v, str):
            raise ValueError(f"{name}: expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise ValueError(f"{name}: expected one of {list(choices)}, got {v!r}")
        return v
    if origin in (tuple, list) or tp in (tuple, list):
        if not isinstance(v, (list, tuple)):
            raise ValueError(f"{name}: expected a list, got {v!r}")
        item = args[0] if args else Any
        out = [v_ if item is Any else _check(f"{name}[{i}]", item, v_, {"choices": choices}) for i, v_ in enumerate(v)]
        return tuple(out)
    if origin in (dict, Mapping) or tp in (dict, Mapping):
        if not isinstance(v, Mapping):
            raise ValueError(f"{name}: expected a table, got {v!r}")
        return dict(v)
    return v


def parse(cls: type[T], params: Mapping | None, prefix: str = "") -> T:
    """``cls`` built from ``params``: unknown keys, wrong types and values out of
    range raise ValueError naming the field (with ``prefix``) and what was expected."""
    params = dict(params or {})
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ValueError(f"{prefix}{unknown[0]}: unknown parameter; expected one of {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {k: _check(f"{prefix}{k}", hints[k], v, fields[k].metadata) for k, v in params.items()}
    try:
        return cls(**kwargs)
    except ValueError as e:  # a cross-field check in __post_init__
        raise ValueError(f"{prefix}{e}" if prefix else str(e)) from None


def validate(obj: Any) -> None:
    """Check every field of a frozen parameter dataclass against its declared type,
    range and choices, ints declared float becoming floats; ValueError naming the
    field. For ``__post_init__``, so that a dataclass built directly is checked as
    :func:`parse` checks a table."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        object.__setattr__(obj, f.name, _check(f.name, hints[f.name], getattr(obj, f.name), f.metadata))


def to_plain(obj: Any) -> Any:
    """A parameter dataclass as TOML/msgpack-able plain data."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_plain(x) for x in obj]
    return obj


def describe(params: Any, prefix: str = "") -> list[dict]:
    """One row per parameter of a parameter dataclass (or of an instance, whose values
    are then the defaults shown): name, type, default, range or choices, help. A field
    whose value is itself a parameter dataclass is listed by its fields, ``field.sub``."""
    cls = params if isinstance(params, type) else type(params)
    values = params
    if isinstance(params, type):
        try:
            values = cls()
        except (ValueError, TypeError):   # a setting without a usable default (e.g. a level's robots)
            values = None
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        default = getattr(values, f.name) if values is not None else (
            f.default if f.default is not dataclasses.MISSING else
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        if dataclasses.is_dataclass(default):
            rows += describe(default, prefix=f"{prefix}{f.name}.")
            continue
        m = f.metadata
        allowed = (list(typing.get_args(tp)) if typing.get_origin(tp) is Literal else
                   list(m["choices"]) if m.get("choices") else _range_text(m).strip())
        rows.append({"name": prefix + f.name, "type": getattr(tp, "__name__", str(tp).replace("typing.", "")),
                     "default": to_plain(default), "allowed": allowed, "help": m.get("help", "")})
    return rows

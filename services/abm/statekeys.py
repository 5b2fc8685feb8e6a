"""State / command keys: normalisation and their msgpack ("wire") form.

Keys are ints, strs or (nested) tuples of them. numpy integers are turned into
Python ints so that keys hash, compare and serialise the same everywhere.
On the wire a tuple is a list (msgpack has no tuple); lists come back as tuples.
"""
from __future__ import annotations

import numbers
from typing import Any, Hashable

Key = Hashable


def norm_key(k: Any) -> Key:
    t = type(k)
    if t is int or t is str:                       # fast paths: already normal
        return k
    if t is tuple:
        for x in k:
            if type(x) is not int:
                break
        else:
            return k
    if isinstance(k, tuple):
        return tuple(norm_key(x) for x in k)
    if isinstance(k, (bool, str)):
        return k
    if isinstance(k, numbers.Integral):
        return int(k)
    if isinstance(k, (list,)):
        return tuple(norm_key(x) for x in k)
    if hasattr(k, "tolist"):  # numpy array
        return norm_key(k.tolist())
    raise TypeError(f"key {k!r}: expected an int, str or tuple of them")


def key_to_wire(k: Key) -> Any:
    if isinstance(k, tuple):
        return [key_to_wire(x) for x in k]
    return k


def key_from_wire(k: Any) -> Key:
    if isinstance(k, list):
        return tuple(key_from_wire(x) for x in k)
    return k


def find_row(tables: dict, command: Any, state: Any) -> tuple[Any, int | None]:
    """(the command's table or None, the state's row in it or None) of a learner's
    per-command tables (objects with an ``index`` dict from state to row)."""
    t = tables.get(norm_key(command))
    return t, (None if t is None else t.index.get(norm_key(state)))

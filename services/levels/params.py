"""Checking a level plugin's ``params`` against its defaults (one place for the
messages a bad deployment file gets)."""
from __future__ import annotations


def merged_params(level: str, params: dict, defaults: dict, non_negative: tuple[str, ...] = ()) -> dict:
    """``defaults`` overridden by ``params``; unknown keys and numbers that must be
    >= 0 raise ValueError naming the parameter and what was expected."""
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"unknown {level} parameter(s) {sorted(unknown)}; expected {sorted(defaults)}")
    p = {**defaults, **params}
    for k in non_negative:
        if isinstance(p[k], bool) or not isinstance(p[k], (int, float)) or p[k] < 0:
            raise ValueError(f"{k}: expected a number >= 0, got {p[k]!r}")
    return p

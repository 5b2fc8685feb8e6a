"""Joint leg actions of the locomotion ABM (paper Eqs. 11-12).

An action is one command per leg, ``u = (c_leg0, ..., c_leg3)``, each one of
``LEG_OPTIONS``; the joint action is coded as an int in ``0 .. n_options**n_legs - 1``
(625 for 4 legs x 5 options) with **leg0 the least significant digit**:
``u = sum_i legs[i] * n_options**i``.
"""
from __future__ import annotations

from collections.abc import Sequence

#: Per-leg commands in code order (Eq. 11): hold, extend / retract vertical
#: (foot down / up), extend / retract horizontal (leg to the front / rear).
LEG_OPTIONS: tuple[str, ...] = ("hold", "v_ex", "v_rt", "h_ex", "h_rt")
HOLD, V_EX, V_RT, H_EX, H_RT = range(5)
N_LEGS = 4
N_OPTIONS = len(LEG_OPTIONS)
N_ACTIONS = N_OPTIONS**N_LEGS  # 625


def n_actions(n_legs: int = N_LEGS, n_options: int = N_OPTIONS) -> int:
    return n_options**n_legs


def encode_action(legs: Sequence[int], n_options: int = N_OPTIONS) -> int:
    """Per-leg commands (leg0 first) -> joint action int (leg0 least significant)."""
    u = 0
    for i in range(len(legs) - 1, -1, -1):
        c = int(legs[i])
        if not 0 <= c < n_options:
            raise ValueError(f"leg {i}: command {c} not in 0..{n_options - 1}")
        u = u * n_options + c
    return u


def decode_action(u: int, n_legs: int = N_LEGS, n_options: int = N_OPTIONS) -> tuple[int, ...]:
    """Joint action int -> per-leg commands ``(c_leg0, ..., c_leg{n-1})``."""
    u = int(u)
    if not 0 <= u < n_options**n_legs:
        raise ValueError(f"action {u} not in 0..{n_options**n_legs - 1}")
    legs = []
    for _ in range(n_legs):
        u, c = divmod(u, n_options)
        legs.append(c)
    return tuple(legs)


def action_names(u: int, n_legs: int = N_LEGS) -> tuple[str, ...]:
    """Joint action int -> per-leg command names, e.g. ``('hold', 'v_rt', ...)``."""
    return tuple(LEG_OPTIONS[c] for c in decode_action(u, n_legs, N_OPTIONS))

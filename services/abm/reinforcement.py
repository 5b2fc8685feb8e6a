"""Reinforcement signals of an ABM (paper Eq. 1, and the generic form of Eq. 15).

Eq. 1: total reinforcement ``r_t = a_e*r_e + a_g*r_g + a_s*r_s`` where ``r_e``
is environment-based (the cost reported by the level below), ``r_g``
goal-based (from the level above) and ``r_s`` sensor-based (pain/fear from the
level's own sensors); the ``a``'s are relative importances (default 1, 1, 1).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from dacs_bus.params import param


@dataclass(frozen=True)
class ReinforcementWeights:
    """The relative importances ``a_e, a_g, a_s`` of Eq. 1."""

    a_e: float = param(1.0, "Eq. 1: the weight of r_e, the level below's cost (or the body's effort)")
    a_g: float = param(1.0, "Eq. 1: the weight of r_g, the level above's judgement")
    a_s: float = param(1.0, "Eq. 1: the weight of r_s, the level's own pain")

    def total(self, r_e: float, r_g: float, r_s: float) -> float:
        """Eq. 1: ``r_t = a_e*r_e + a_g*r_g + a_s*r_s``."""
        return self.a_e * float(r_e) + self.a_g * float(r_g) + self.a_s * float(r_s)

    def shared(self, r_e: float, r_s: float) -> float:
        """The command-independent part of Eq. 1: ``a_e*r_e + a_s*r_s``."""
        return self.a_e * float(r_e) + self.a_s * float(r_s)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def coerce(cls, w) -> "ReinforcementWeights":
        """From None (defaults), a mapping ``{a_e, a_g, a_s}``, a sequence, or itself."""
        if w is None:
            return cls()
        if isinstance(w, cls):
            return w
        if isinstance(w, Mapping):
            return cls(**w)
        return cls(*w)


def total_reinforcement(
    r_e: float, r_g: float, r_s: float, a_e: float = 1.0, a_g: float = 1.0, a_s: float = 1.0
) -> float:
    """Eq. 1: ``r_t = a_e*r_e + a_g*r_g + a_s*r_s``."""
    return a_e * float(r_e) + a_g * float(r_g) + a_s * float(r_s)


def goal_reinforcement(achieved: bool, R_g: float = 1.0) -> float:
    """Eq. 15: ``r_g = 0`` if the command was performed, else ``-R_g``."""
    return 0.0 if achieved else -float(R_g)

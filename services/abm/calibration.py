"""The weight of a distance potential at which walking straight to the goal costs nothing net.

A level above locomotion that is shaped by a distance potential (``Phi = -d / scale``, the
hunger drive's) learns best when the weight ``w`` of ``w * (Phi(end) - Phi(start))`` cancels
what walking straight at the goal costs per tick: then ``w * Phi`` is (minus) the cost to
go of the walk, the potential Ng, Harada & Russell (1999) call ideal, and a state that hides
the distance (a smell sector) has one evaluation whatever the distance. A weight too small
leaves each state's evaluation a mean over the distances it aliases (a spread of ~100 per
metre at the learned gaits' 0.6-1 cm per tick), larger than the differences between its
commands (measured; docs/hierarchy.md). The right weight depends on the gait's speed,
which differs between seeds and drops after a fault, so it is measured: the ratio of the
cost to the potential gained over the ticks spent walking at the goal, forgetting slowly.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ShapingCalibration:
    """``weight = sum(cost) / sum(gain)`` over the ticks spent walking at the goal
    (each sum forgetting by ``forget`` per tick added); ``prior`` until ``min_ticks``
    (forgetting) ticks are in or while nothing was gained; at most ``max_weight``."""
    prior: float
    forget: float = 0.999
    min_ticks: float = 50.0
    max_weight: float = 10.0
    cost: float = 0.0
    gain: float = 0.0
    ticks: float = 0.0

    def add(self, cost: float, gain: float) -> None:
        """One tick of walking at the goal: its cost (-r_t, > 0) and the potential gained."""
        f = self.forget
        self.cost, self.gain, self.ticks = f * self.cost + cost, f * self.gain + gain, f * self.ticks + 1.0

    def readapt(self) -> None:
        """The body changed (a fault): what was measured counts as ``min_ticks`` ticks,
        so the changed gait's own ticks take over within a few hundred."""
        if self.ticks > self.min_ticks:
            k = self.min_ticks / self.ticks
            self.cost, self.gain, self.ticks = k * self.cost, k * self.gain, self.min_ticks

    @property
    def weight(self) -> float:
        if self.ticks < self.min_ticks or self.gain <= 0.0:
            return self.prior
        return min(self.max_weight, max(0.0, self.cost / self.gain))

    def state_dict(self) -> dict:
        return {"cost": self.cost, "gain": self.gain, "ticks": self.ticks}

    def load_state_dict(self, d: dict) -> None:
        self.cost, self.gain, self.ticks = float(d["cost"]), float(d["gain"]), float(d["ticks"])

"""Cost per performed step, and convergence (issue "Adaptive behaviour modules", 6).

A *step* of a command c ends with a transition under c that the level above
judged performed; its cost is the sum of ``-r_t`` over the transitions under
c since the previous performed step of c, or since c was commanded (a gait
switch drops the unfinished part). The first step after a switch is the
*transition* step.

Convergence of one gait in one phase: costs x_1..x_n at ticks t_i (from the
phase's start); F = mean of the last max(20, ceil(0.2 n)); m_i = mean of
x_(i-19)..x_i; converged at t_k, k the smallest i >= 20 with
|m_j - F| <= 0.1 F for every j >= i; none if n < 40.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Step:
    tick: int  # tick at which the performed transition was sensed
    command: int
    cost: float
    ticks: int
    first_after_switch: bool


class StepCounter:
    """Feed one transition per tick; get a :class:`Step` when one completes."""

    def __init__(self):
        self.command: int | None = None
        self.acc = 0.0
        self.n = 0
        self.first = True

    def feed(self, tick: int, command: int, r_t: float, performed: bool) -> Step | None:
        if command != self.command:
            self.command, self.acc, self.n, self.first = command, 0.0, 0, True
        self.acc -= r_t
        self.n += 1
        if not performed:
            return None
        step = Step(tick, command, self.acc, self.n, self.first)
        self.acc, self.n, self.first = 0.0, 0, False
        return step

    def state_dict(self) -> dict:
        return {"command": self.command, "acc": self.acc, "n": self.n, "first": self.first}

    def load_state_dict(self, d: dict) -> None:
        self.command, self.acc, self.n, self.first = d["command"], d["acc"], d["n"], d["first"]


def converged_at(ticks: list[int], costs: list[float], window: int = 20, tol: float = 0.1) -> int | None:
    """The tick t_k at which a gait's cost per step converged (see module doc)."""
    n = len(costs)
    if n < 2 * window:
        return None
    tail = max(window, math.ceil(0.2 * n))
    F = sum(costs[-tail:]) / tail
    # m_i for i = window..n (1-based); find the smallest i with all later within the band
    run = sum(costs[:window])
    means = [run / window]
    for i in range(window, n):
        run += costs[i] - costs[i - window]
        means.append(run / window)
    k = None
    for j in range(len(means) - 1, -1, -1):
        if abs(means[j] - F) <= tol * abs(F):
            k = j
        else:
            break
    return None if k is None else ticks[k + window - 1]


class RecentCosts:
    """The last ``n`` step costs per command, for the live progress line
    (``fwd 6.0 back 6.1 left - right 1.8``)."""

    def __init__(self, names: tuple[str, ...], n: int = 20):
        self.names, self.n = names, n
        self.costs: dict[int, list[float]] = {c: [] for c in range(len(names))}

    def add(self, step: Step | None) -> None:
        if step is not None:
            rec = self.costs[step.command]
            rec.append(step.cost)
            del rec[:-self.n]

    def line(self) -> str:
        return " ".join(f"{name} {sum(v) / len(v):.1f}" if (v := self.costs[c]) else f"{name} -"
                        for c, name in enumerate(self.names))

    def state_dict(self) -> dict:
        return {str(k): list(v) for k, v in self.costs.items()}

    def load_state_dict(self, state: dict) -> None:
        self.costs = {int(k): list(v) for k, v in state.items()}

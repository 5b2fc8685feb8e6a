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

That tick compares a run only with its own end: a gait whose cost still falls
late in the phase "converges" late however fast it learned. To compare learners,
:func:`reached_at` measures against one cost level L for all (e.g. what a lone
robot ends at): the smallest i >= 20 with m_j <= 1.1 L for every j >= i.
"""
from __future__ import annotations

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


def rolling_means(costs: list[float], window: int) -> list[float]:
    """m_i = mean of x_(i-window+1)..x_i for i = window..n (1-based)."""
    run = sum(costs[:window])
    means = [run / window]
    for i in range(window, len(costs)):
        run += costs[i] - costs[i - window]
        means.append(run / window)
    return means


def _stays_from(ticks: list[int], means: list[float], ok, window: int) -> int | None:
    """The tick of the smallest i with ``ok(m_j)`` for every j >= i (None: not the last)."""
    k = None
    for j in range(len(means) - 1, -1, -1):
        if not ok(means[j]):
            break
        k = j
    return None if k is None else ticks[k + window - 1]


def converged_at(ticks: list[int], costs: list[float], window: int = 20, tol: float = 0.1) -> int | None:
    """The tick t_k at which a gait's cost per step converged (see module doc)."""
    if len(costs) < 2 * window:
        return None
    F = final_cost(costs, window)
    return _stays_from(ticks, rolling_means(costs, window), lambda m: abs(m - F) <= tol * abs(F), window)


def reached_at(ticks: list[int], costs: list[float], level: float, window: int = 20,
               tol: float = 0.1) -> int | None:
    """The tick from which a gait's rolling mean cost per step (``window`` steps) stays
    at or below ``(1 + tol) * level`` to the end (see module doc); None if it has fewer
    than ``window`` steps or its last rolling mean is above."""
    if len(costs) < window:
        return None
    bar = (1.0 + tol) * level
    return _stays_from(ticks, rolling_means(costs, window), lambda m: m <= bar, window)


def mean_over_gaits(gaits: dict, window: int = 20) -> tuple[list[int], list[float]]:
    """A robot's cost per step over its gaits: at each step (of any gait, in tick order)
    once every gait has ``window`` steps, the mean over the gaits of each gait's rolling
    mean of its last ``window`` step costs. ``gaits``: gait -> (ticks, costs)."""
    steps = sorted((t, g, c) for g, (ts, cs) in gaits.items() for t, c in zip(ts, cs))
    last: dict = {g: [] for g in gaits}
    ticks, means = [], []
    for t, g, c in steps:
        rec = last[g]
        rec.append(c)
        del rec[:-window]
        if all(len(v) == window for v in last.values()):
            ticks.append(t)
            means.append(sum(sum(v) / window for v in last.values()) / len(last))
    return ticks, means


def final_cost(costs: list[float], least: int = 20) -> float | None:
    """F of the module doc: the mean of the last max(least, ceil(0.2 n)) costs."""
    if not costs:
        return None
    tail = costs[-max(least, -(-len(costs) // 5)):]
    return sum(tail) / len(tail)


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

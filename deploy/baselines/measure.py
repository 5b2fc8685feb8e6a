"""Cost per performed step of a learner run through ``dacs/Locomotion-v0``.

The ABM's figure comes from its trace (``deploy.reports.analysis``); a baseline has no
trace, so its steps are counted from the environment's ``info`` with the very
counter the ABM's steps come from (:class:`services.abm.costs.StepCounter`): a
step's cost is the sum of the paper's r_t cost (-r_t, Eq. 1) over the ticks
since the previous performed step; a reset drops the unfinished part, as a
reset or resume does in a trace. Costs are those paid while learning
(exploration included), as the ABM's are.

Figures, over the performed steps in order (x_i at tick t_i):

* ``ticks_to_within(target)``: the first t_i at which the mean of the last
  ``window`` (20, the convergence criterion's window) step costs is at most
  ``(1 + tol) * target``: the baseline's cost per performed step is within 10%
  of the ABM's converged cost (or below it);
* ``best()``: the lowest such rolling mean, and the tick it was reached;
* ``final()``: the mean of the last max(20, ceil(n / 5)) costs, the rule of
  the ABM's ``final_cost_per_step`` (``deploy.reports.analysis.summarize``);
* ``converged_at()``: the convergence tick of the ABM's criterion
  (:func:`services.abm.costs.converged_at`) applied to the baseline's own costs.
"""
from __future__ import annotations

import math

from services.abm.costs import StepCounter, converged_at, rolling_means

WINDOW = 20  # the convergence criterion's rolling window (services.abm.costs)


class StepCosts:
    """Feed one environment tick at a time; keeps the performed steps' (tick, cost)."""

    def __init__(self, window: int = WINDOW):
        self.window = window
        self.counter = StepCounter()
        self.ticks: list[int] = []
        self.costs: list[float] = []

    def reset(self) -> None:
        """An episode starts: the unfinished step is dropped."""
        self.counter = StepCounter()

    def feed(self, tick: int, cost: float, performed: bool) -> float | None:
        """One tick's cost (-r_t >= 0) and verdict; the step's cost when one completes."""
        st = self.counter.feed(tick, 0, -float(cost), bool(performed))
        if st is None:
            return None
        self.ticks.append(tick)
        self.costs.append(st.cost)
        return st.cost

    def rolling(self) -> list[float]:
        """The mean of the last ``window`` step costs at each step from the ``window``-th on."""
        return rolling_means(self.costs, self.window) if len(self.costs) >= self.window else []

    def recent(self) -> float | None:
        """The current rolling mean (None before ``window`` steps)."""
        if len(self.costs) < self.window:
            return None
        return sum(self.costs[-self.window:]) / self.window

    def ticks_to_within(self, target: float | None, tol: float = 0.1) -> int | None:
        """The first tick at which the rolling mean is at most (1 + tol) * target (None: never)."""
        if target is None:
            return None
        for k, m in enumerate(self.rolling()):
            if m <= (1.0 + tol) * target:
                return self.ticks[k + self.window - 1]
        return None

    def best(self) -> tuple[float | None, int | None]:
        """(the lowest rolling mean, the tick it was first reached); (None, None) before ``window`` steps."""
        r = self.rolling()
        if not r:
            return None, None
        k = min(range(len(r)), key=r.__getitem__)
        return r[k], self.ticks[k + self.window - 1]

    def final(self) -> float | None:
        """The mean of the last max(20, ceil(n / 5)) step costs (the ABM's final_cost_per_step)."""
        if not self.costs:
            return None
        tail = self.costs[-max(WINDOW, math.ceil(len(self.costs) / 5)):]
        return sum(tail) / len(tail)

    def converged_at(self) -> int | None:
        return converged_at(self.ticks, self.costs, window=self.window)

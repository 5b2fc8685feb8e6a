"""The exploration term zeta of Eq. 3: ``u* = argmax_u (Q^c[s,u] + zeta)``.

The paper calls zeta "a random valued function" whose influence fades as Q
converges, and mentions "the index of adaption k"; the exact form is
unreadable. Here ``k`` is read as ``n``, the number of real adaptations (TD
updates) of ``Q^c[s, .]`` so far (the per-(command, state) visit count the
learner keeps), and zeta is the paper's literal form, Q plus a random valued
function: ``zeta_u ~ U(0, z0 / (1 + n / n0))`` drawn independently for every
allowed action. Its effect is relative: only actions within about
``z0 / (1 + n / n0)`` of the best compete; with a pessimistic ``q_init`` it is
the initialisation that drives the (systematic) trying of untried actions
where everything tried is worse. Exact ties of the maximum are broken
uniformly by the learner's seeded RNG (passed in; the strategy holds no state).

Measured (docs/history.md, "Options removed from the code"): on the locomotion ABM the random
bonus (z0 1, n0 10) gave final costs per step of 4.6-10.9 against 19-80 for
epsilon-greedy with eps = 1 / (1 + n / 50), and Boltzmann choice scales badly
with 625 actions; on the navigation ABM z0 = 20 lost meals. Those strategies
were removed; where a task has loops a pessimistic start cannot escape (the toy
ring of :mod:`services.abm.toy`), a start nearer the true costs does it. The
locomotion level's default is a broader, longer bonus (z0 5, n0 100): its steps a
third cheaper over thirty seeds (docs/history.md, the ninth round).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dacs_bus.params import param, validate


@dataclass(frozen=True)
class ExplorationParams:
    """zeta of Eq. 3: a random bonus ``U(0, z0 / (1 + n / n0))`` per allowed action."""
    z0: float = param(1.0, "the bonus's scale at the first visit (0: greedy, random tie-break)", ge=0.0)
    n0: float = param(10.0, "the visits over which the scale halves", gt=0.0)

    def __post_init__(self) -> None:
        validate(self)


def argmax_random_tie(values: np.ndarray, rng: np.random.Generator) -> int:
    """Index of the maximum of ``values``; exact ties broken uniformly by ``rng``."""
    best = np.flatnonzero(values == values.max())
    if best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


class RandomBonus:
    """Eq. 3 with ``zeta_u ~ U(0, z0 / (1 + n / n0))`` independently per action."""

    def __init__(self, params: ExplorationParams = ExplorationParams()):
        self.z0, self.n0 = float(params.z0), float(params.n0)

    def scale(self, n: int) -> float:
        return self.z0 * (1.0 / (1.0 + n / self.n0))

    def select(self, q: np.ndarray, n: int, rng: np.random.Generator, allowed: np.ndarray | None = None) -> int:
        """The action of Eq. 3 for the row ``q = Q^c[s, :]`` at adaptation count ``n``,
        among ``allowed`` (an index array; None: all)."""
        if allowed is not None:
            if allowed.size == 0:
                raise ValueError("no allowed action")
            return int(allowed[self.select(q[allowed], n, rng)])
        scale = self.scale(n)
        if scale > 0.0:
            q = q + rng.uniform(0.0, scale, size=q.shape)
        return argmax_random_tie(q, rng)


__all__ = ["ExplorationParams", "RandomBonus", "argmax_random_tie"]

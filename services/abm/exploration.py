"""The exploration term zeta of Eq. 3: ``u* = argmax_u (Q^c[s,u] + zeta)``.

The paper calls zeta "a random valued function" whose influence fades as Q
converges, and mentions "the index of adaption k"; the exact form is
unreadable. Here ``k`` is read as ``n``, the number of real adaptations
(TD updates) of ``Q^c[s, .]`` so far, i.e. the per-(command, state) visit
count kept by the learner, and every strategy is scaled by a decay ``d(n)``:

- ``"inverse"``:      ``d(n) = 1 / (1 + n / n0)`` (default)
- ``"exponential"``:  ``d(n) = rate ** n``
- ``"constant"``:     ``d(n) = 1``

Strategies (select by name with :func:`make_exploration`):

- ``"random_bonus"`` (**default**, ``z0=1, n0=10``): ``zeta_u ~ U(0, z0 * d(n))``
  drawn independently for every allowed action, then ``argmax_u (Q + zeta)``:
  the paper's literal form (Q plus a random valued function). Its effect is
  relative: only actions within about ``z0*d(n)`` of the best compete; with
  the pessimistic ``q_init`` it is the initialisation that drives the
  (systematic) trying of untried actions where everything tried is worse.
- ``"epsilon_greedy"`` (``eps0=1, n0=50``): with probability
  ``max(eps_min, eps0 * d(n))`` a uniformly random allowed action, else the
  greedy one (as Eq. 3: zeta = +inf on one random action, 0 elsewhere).
- ``"boltzmann"``: softmax over ``Q / tau``, ``tau = max(tau_min, tau0 * d(n))``.
- ``"greedy"``: ``zeta = 0``.

Exact ties of the maximum are always broken uniformly by the learner's seeded
RNG (which is passed in; strategies hold no state of their own).

Choosing (measured):

- Locomotion (``deploy/paper.toml`` intact phase: 4 gaits, shared judgements,
  pruned actions; 8000 ticks, ``TDLearner`` "td", seeds 1-3): final cost per
  performed step 4.6-10.9 with ``random_bonus`` (1, 10) against 19-80 with
  ``epsilon_greedy`` (1, 50), whose ``eps = 1/(1 + n/50)`` decays too slowly
  for that many states; ``epsilon_greedy`` (0.1, 50) gave 4.6-11.2. Hence the
  default (the paper's literal form, no worse there).
- Toy ring of :mod:`services.abm.toy` with goal = every forward step (6
  states, 2 commands judged together): the pessimistic ``q_init`` makes an
  untried action look worse than a tried one leading next to a goal, so the
  learner can lock into a short loop (step forward, step back: goal every
  second tick). Escaping needs untried actions tried however bad they look.
  With several near-equal tried actions the largest of their bonuses nearly
  always beats a far-behind untried one: the default stayed in such loops on
  16-20 of 20 seeds (8 actions; td or its since removed dyna option; 1 or 2
  commands), larger z0 (8, 12) with n0 50-200 on 9-10 of 10, while
  ``epsilon_greedy(1, n0=50)`` learned both cycles on 5/5 seeds with 8, 16 and
  32 actions, td and dyna (20/20 with 8). Use it where such traps matter and
  states are few.
- Boltzmann scales badly with many actions: 600 pessimistic untried actions
  together outweigh one good one unless tau is small.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

DECAYS = ("inverse", "exponential", "constant")


class Decay:
    """Decay ``d(n)`` of the exploration scale in the adaptation count ``n``."""

    def __init__(self, kind: str = "inverse", n0: float = 10.0, rate: float = 0.95):
        if kind not in DECAYS:
            raise ValueError(f"unknown decay {kind!r}; choose one of {DECAYS}")
        if kind == "inverse" and not n0 > 0:
            raise ValueError("inverse decay needs n0 > 0")
        if kind == "exponential" and not 0.0 <= rate <= 1.0:
            raise ValueError("exponential decay needs 0 <= rate <= 1")
        self.kind, self.n0, self.rate = kind, float(n0), float(rate)

    def __call__(self, n: int) -> float:
        if self.kind == "inverse":
            return 1.0 / (1.0 + n / self.n0)
        if self.kind == "exponential":
            return self.rate ** n
        return 1.0

    def config(self) -> dict:
        return {"decay": self.kind, "n0": self.n0, "rate": self.rate}


def argmax_random_tie(values: np.ndarray, rng: np.random.Generator) -> int:
    """Index of the maximum of ``values``; exact ties broken uniformly by ``rng``."""
    best = np.flatnonzero(values == values.max())
    if best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


class Exploration:
    """Base class: ``select(q, n, rng, allowed) -> action``.

    ``q`` is the row ``Q^c[s, :]``, ``n`` the adaptation count of (c, s),
    ``allowed`` an index array of allowed actions or None for all.
    """

    name = "base"
    default_n0 = 10.0

    def __init__(self, decay: str = "inverse", n0: float | None = None, rate: float = 0.95):
        self.decay = Decay(decay, self.default_n0 if n0 is None else n0, rate)

    def _choose(self, q: np.ndarray, n: int, rng: np.random.Generator) -> int:
        raise NotImplementedError

    def select(self, q: np.ndarray, n: int, rng: np.random.Generator,
               allowed: np.ndarray | None = None) -> int:
        if allowed is None:
            return self._choose(q, n, rng)
        if allowed.size == 0:
            raise ValueError("no allowed action")
        return int(allowed[self._choose(q[allowed], n, rng)])

    def params(self) -> dict:
        return {}

    def config(self) -> dict:
        return {"name": self.name, **self.params(), **self.decay.config()}


class RandomBonus(Exploration):
    """Eq. 3 with ``zeta_u ~ U(0, z0 * d(n))`` independently per action."""

    name = "random_bonus"

    def __init__(self, z0: float = 1.0, **decay):
        super().__init__(**decay)
        if z0 < 0:
            raise ValueError("z0 must be >= 0")
        self.z0 = float(z0)

    def scale(self, n: int) -> float:
        return self.z0 * self.decay(n)

    def _choose(self, q, n, rng):
        scale = self.scale(n)
        if scale > 0.0:
            q = q + rng.uniform(0.0, scale, size=q.shape)
        return argmax_random_tie(q, rng)

    def params(self):
        return {"z0": self.z0}


class EpsilonGreedy(Exploration):
    """Random allowed action with probability ``max(eps_min, eps0*d(n))``, else greedy."""

    name = "epsilon_greedy"
    default_n0 = 50.0

    def __init__(self, eps0: float = 1.0, eps_min: float = 0.0, **decay):
        super().__init__(**decay)
        if not (0 <= eps_min <= 1 and 0 <= eps0 <= 1):
            raise ValueError("eps0 and eps_min must be in [0, 1]")
        self.eps0, self.eps_min = float(eps0), float(eps_min)

    def epsilon(self, n: int) -> float:
        return max(self.eps_min, self.eps0 * self.decay(n))

    def _choose(self, q, n, rng):
        if rng.random() < self.epsilon(n):
            return int(rng.integers(q.size))
        return argmax_random_tie(q, rng)

    def params(self):
        return {"eps0": self.eps0, "eps_min": self.eps_min}


class Boltzmann(Exploration):
    """Softmax choice, ``P(u) ~ exp(Q[s,u] / tau)``, ``tau = max(tau_min, tau0*d(n))``."""

    name = "boltzmann"

    def __init__(self, tau0: float = 1.0, tau_min: float = 0.01, **decay):
        super().__init__(**decay)
        if not (tau_min > 0 and tau0 > 0):
            raise ValueError("tau0 and tau_min must be > 0")
        self.tau0, self.tau_min = float(tau0), float(tau_min)

    def temperature(self, n: int) -> float:
        return max(self.tau_min, self.tau0 * self.decay(n))

    def _choose(self, q, n, rng):
        z = (q - q.max()) / self.temperature(n)
        p = np.exp(z)
        p /= p.sum()
        return int(rng.choice(q.size, p=p))

    def params(self):
        return {"tau0": self.tau0, "tau_min": self.tau_min}


class Greedy(Exploration):
    """``zeta = 0``: pure argmax, random tie-break."""

    name = "greedy"

    def _choose(self, q, n, rng):
        return argmax_random_tie(q, rng)


STRATEGIES: dict[str, type[Exploration]] = {
    c.name: c for c in (RandomBonus, EpsilonGreedy, Boltzmann, Greedy)
}
DEFAULT_EXPLORATION = "random_bonus"


def make_exploration(spec: str | Mapping | Exploration | None = None, **params) -> Exploration:
    """Build a strategy from a name (+ params), a config dict ``{"name": ..., ...}``
    (as returned by ``Exploration.config()``), or pass an instance through."""
    if isinstance(spec, Exploration):
        if params:
            raise ValueError("params given with an Exploration instance")
        return spec
    if spec is None:
        spec = DEFAULT_EXPLORATION
    if isinstance(spec, Mapping):
        params = {**{k: v for k, v in spec.items() if k != "name"}, **params}
        spec = spec.get("name", DEFAULT_EXPLORATION)
    try:
        cls = STRATEGIES[spec]
    except KeyError:
        raise ValueError(f"unknown exploration {spec!r}; choose one of {sorted(STRATEGIES)}") from None
    return cls(**params)


__all__ = [
    "Decay", "Exploration", "RandomBonus", "EpsilonGreedy", "Boltzmann", "Greedy",
    "STRATEGIES", "DEFAULT_EXPLORATION", "make_exploration", "argmax_random_tie",
]

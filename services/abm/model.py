"""A learner that evaluates from a model of the level's own transitions (``learner_kind = "model"``).

For a level whose own transitions are few and long, and whose costs vary
widely from one transition to the next (the global navigation level: a
transition is a walk to a doorway or to the food, tens to hundreds of ticks),
the TD rule's fixed step size keeps the evaluations as noisy as the last few
walks, and a value learned at one room reaches the rooms before it only as
often as they are walked again. This learner keeps, per command, state and
action, what its real transitions gave: their number, the mean of r_t
(Eq. 1) and how often each next state followed (and whether the command was
performed there). After every real transition it sweeps the model (value
iteration, Dyna's planning with the whole model: Sutton 1990)::

    Q^c[s, u] = mean r_t(s, u) + gamma * sum_w P(w | s, u) * V^c(w),
    V^c(w) = max_u' Q^c[w, u'],  0 where the command was performed (Eq. 6)

so an evaluation is the sample mean of what was seen, and a cheaper way found
at one state reaches every state that leads there at once. Untried actions
keep ``q_init`` (the exploration start, as in the TD rule); the choice is the
TD learner's (Eq. 3 with the random bonus). It is for small state spaces (a
sweep visits every tried pair); it does not share (the model is not a delta).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from dacs_bus.params import param, validate

from .exploration import ExplorationParams
from .learner import TDLearner
from .statekeys import Key, key_from_wire, key_to_wire


@dataclasses.dataclass(frozen=True)
class ModelParams:
    """The options of :class:`ModelLearner`."""

    gamma: float = param(1.0, "discount gamma of Eq. 4, per own transition", ge=0.0, le=1.0)
    q_init: float = param(0.0, "the evaluation of an untried (state, action) pair")
    exploration: ExplorationParams = param(ExplorationParams(), "zeta of Eq. 3 (services.abm.exploration)")
    sweeps: int = param(50, "the most value-iteration sweeps over the model after a real transition "
                            "(it stops once no evaluation moves by 1e-6)", ge=1)

    def __post_init__(self) -> None:
        validate(self)


class ModelLearner(TDLearner):
    """Per-command evaluations computed from a model of the real transitions."""

    Params = ModelParams
    FORMAT = "dacs.abm.ModelLearner"

    def __init__(self, params: ModelParams, **kw) -> None:
        super().__init__(params, **kw)
        # per command: (s, u) -> [count, sum of r_t, {(w, performed): count}]
        self._model: dict[Key, dict[tuple, list]] = {}

    def _td(self, c: Key, s: Key, u: int, r_t: float, w: Key, achieved: bool) -> None:
        if not 0 <= u < self.n_actions:
            raise ValueError(f"action {u} not in 0..{self.n_actions - 1}")
        t = self._table(c)
        t.visits[t.row(s)] += 1
        self.real_updates += 1
        m = self._model.setdefault(c, {}).setdefault((s, u), [0, 0.0, {}])
        m[0] += 1
        m[1] += r_t
        m[2][(w, achieved)] = m[2].get((w, achieved), 0) + 1
        self._plan(c)

    def _plan(self, c: Key) -> None:
        t, g = self._tables[c], self.params.gamma
        rows = [(t.index[s], u, n, total, list(nexts.items())) for (s, u), (n, total, nexts) in self._model[c].items()]
        for _ in range(self.params.sweeps):
            moved = 0.0
            for r, u, n, total, nexts in rows:
                q = (total + g * sum(k * self._vmax(c, w) for (w, done), k in nexts if not done)) / n
                moved = max(moved, abs(q - t.q[r, u]))
                t.q[r, u] = q
            if moved < 1e-6:
                break

    def track_learned(self) -> None:
        raise ValueError("learner_kind 'model': a model learner does not share (its model is no delta of evaluations)")

    def state_dict(self) -> dict:
        d = super().state_dict()
        d["model"] = [[key_to_wire(c), [[key_to_wire(s), u, n, total, [[key_to_wire(w), done, k]
                                                                          for (w, done), k in nexts.items()]]
                                        for (s, u), (n, total, nexts) in m.items()]]
                      for c, m in self._model.items()]
        return d

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        super().load_state_dict(d, strict)
        self._model = {key_from_wire(c): {(key_from_wire(s), int(u)): [int(n), float(total),
                                                                       {(key_from_wire(w), bool(done)): int(k)
                                                                        for w, done, k in nexts}]
                                          for s, u, n, total, nexts in rows}
                       for c, rows in d.get("model", [])}

"""A hybrid joint / factored TD learner for the locomotion ABM.

Implements :class:`services.abm.protocol.Learner`, like
:class:`services.abm.learner.TDLearner`, for joint actions
``u = sum_i a_i 5**i`` (leg0 least significant, :mod:`services.abm.actions`).

Two evaluation functions per command ``c`` and state ``s``:

* the joint table ``Q^c[s, u]`` of the paper (Eq. 9), defined only for the
  pairs (s, u) tried at least once;
* a per-leg factored estimate ``F^c(s, u) = sum_leg f^c[s, leg, a_leg]``
  (4 x 5 numbers per state), trained on every transition of s.

The *score* ``S^c(s, u)`` is ``Q^c[s, u]`` if (s, u) was tried, else
``F^c(s, u)``: the factored sum replaces the constant ``q_init`` of the paper
as the estimate of an untried pair, a learned prior generalising over the legs
(``f`` starts at ``q_init / 4`` per leg, so before any learning ``S = q_init``
as in the paper).

Equations (paper Eqs. 3-8, with S in place of Q where a value is read):

* Eq. 3  ``u* = argmax_u (S^c(s, u) + zeta)``, zeta from
  :mod:`services.abm.exploration` (default ``random_bonus``), over the
  allowed actions; the exploration index ``n`` is :meth:`visits`.
* Eq. 5/6 ``Q_virtual = max_u S^c(w, u)`` (allowed u), or 0 if u* achieved c.
* Eq. 4  ``e = r_t + gamma Q_virtual - S^c(s, u*)``, r_t from Eq. 1 (summed by
  the caller).
* Eqs. 7-8 joint: ``Q^c[s, u*] = S^c(s, u*) + eta_su e`` with
  ``eta_su = max(eta_min, eta / (1 + k_su) ** eta_power)``, ``k_su`` the
  number of earlier updates of ``Q^c[s, u*]``. With ``eta_power = 0`` (and
  ``eta_min <= eta``) this is the paper's fixed-eta LMS rule; with
  ``eta_power = 1, eta_min = 0`` ``Q^c[s, u*]`` is the running mean of its
  TD targets (the stochastic-approximation rate, for outcomes that vary
  because the quantized state hides the exact pose).
* factored: ``e_f = r_t + gamma Q_virtual - F^c(s, u*)`` and
  ``f^c[s, leg, a_leg] += eta e_f / 4`` for each leg (semi-gradient LMS on
  the additive model).

What differs from the paper: the factored prior for untried pairs, the
per-pair decaying step size and the hysteresis ``stick``; the exploration
index ``n`` counts every update of (c, s) as TDLearner does (with several
judged commands, one per command and transition). (Options measured and
removed: docs/history.md, "Options removed from the code".)

All randomness comes from one seeded PCG64 generator kept in
:meth:`state_dict`; restoring continues identically.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from dacs_bus.params import param, to_plain

from .exploration import RandomBonus
from .learner import TDParams, check_saved, load_since, rng_state_from_wire, rng_state_to_wire
from .sharing import LearnedSince, delta_from_wire, delta_to_wire, group_rows, pool_row, step_retention
from .statekeys import Key, find_row, key_from_wire, key_to_wire, norm_key

if TYPE_CHECKING:
    from .protocol import Outcome

STATE_FORMAT = "dacs.abm.HybridLearner"
STATE_VERSION = 2
N_LEGS, N_OPTIONS = 4, 5


@dataclasses.dataclass(frozen=True)
class HybridParams(TDParams):
    """The options of :class:`HybridLearner`: those of :class:`TDParams` and its own."""

    eta_min: float = param(0.0, "floor under a pair's decaying step size", ge=0.0, le=1.0)
    eta_power: float = param(0.0, "a pair's step size is eta / (1 + k) ** eta_power after k updates (0: fixed eta)",
                             ge=0.0)
    stick: float = param(0.0, "hysteresis: the greedy action changes only for one better by more than this",
                         ge=0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.trace_decay:
            raise ValueError(f"trace_decay: expected 0 (the hybrid learner keeps no traces), got {self.trace_decay}")


class _Rows:
    """Per command: joint rows (NaN = untried), their update counts, factored rows."""

    __slots__ = ("index", "states", "qj", "kj", "qf", "visits", "inc", "n_actions", "f_init")

    def __init__(self, n_actions: int, f_init: float):
        self.index: dict[Key, int] = {}
        self.states: list[Key] = []
        self.n_actions, self.f_init = n_actions, f_init
        self.qj = np.full((8, n_actions), np.nan)
        self.kj = np.zeros((8, n_actions), dtype=np.int64)
        self.qf = np.full((8, N_LEGS, N_OPTIONS), f_init)
        self.visits = np.zeros(8, dtype=np.int64)
        self.inc = np.full(8, -1, dtype=np.int64)

    def row(self, s: Key) -> int:
        r = self.index.get(s)
        if r is None:
            r = len(self.states)
            if r == self.qj.shape[0]:
                g = r
                self.qj = np.vstack([self.qj, np.full((g, self.n_actions), np.nan)])
                self.kj = np.vstack([self.kj, np.zeros((g, self.n_actions), dtype=np.int64)])
                self.qf = np.concatenate([self.qf, np.full((g, N_LEGS, N_OPTIONS), self.f_init)])
                self.visits = np.concatenate([self.visits, np.zeros(g, dtype=np.int64)])
                self.inc = np.concatenate([self.inc, np.full(g, -1, dtype=np.int64)])
            self.index[s] = r
            self.states.append(s)
        return r


class HybridLearner:
    """Joint tabular TD with a learned per-leg factored prior for untried actions.

    ``params``: :class:`HybridParams`; ``n_actions`` must be 625 (4 legs x 5
    options); ``seed`` of the learner's RNG; ``allowed_fn``: an optional pure
    function ``state -> allowed actions`` (bool mask or index list), for Eq. 3
    and every ``max_u`` of Eq. 5."""

    def __init__(self, params: HybridParams, *, n_actions: int, seed: int,
                 allowed_fn: Callable[[Key], Any] | None = None):
        if not isinstance(params, HybridParams):
            raise TypeError(f"params: expected HybridParams, got {type(params).__name__}")
        if n_actions != N_OPTIONS ** N_LEGS:
            raise ValueError(f"HybridLearner factors {N_LEGS} legs x {N_OPTIONS} options: n_actions must be 625")
        self.params = params
        self.n_actions = n_actions
        self.exploration = RandomBonus(params.exploration)
        self.seed = int(seed)
        self.allowed_fn = allowed_fn
        self._allowed_cache: dict[Key, np.ndarray] = {}
        u = np.arange(n_actions)
        self._digits = [(u // N_OPTIONS ** i) % N_OPTIONS for i in range(N_LEGS)]
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._tables: dict[Key, _Rows] = {}
        self.real_updates = 0
        self._since: LearnedSince | None = None  # updates since the last export (sharing on)

    def config(self) -> dict:
        return to_plain(self.params)

    @property
    def gamma(self) -> float:
        return self.params.gamma

    # ---- helpers -------------------------------------------------------
    def _allowed(self, s: Key) -> np.ndarray:
        a = self._allowed_cache.get(s)
        if a is None:
            a = None if self.allowed_fn is None else self.allowed_fn(s)
            if a is None:  # no restriction: every action
                a = np.arange(self.n_actions)
            else:
                a = np.asarray(a)
                a = np.flatnonzero(a) if a.dtype == bool else a.astype(np.intp).ravel()
            self._allowed_cache[s] = a
        return a

    def _table(self, c: Key) -> _Rows:
        t = self._tables.get(c)
        if t is None:
            t = self._tables[c] = _Rows(self.n_actions, self.params.q_init / N_LEGS)
        return t

    def _fsum(self, qf: np.ndarray, u) -> np.ndarray | float:
        d = self._digits
        return qf[0, d[0][u]] + qf[1, d[1][u]] + qf[2, d[2][u]] + qf[3, d[3][u]]

    def _scores(self, t: _Rows, r: int, idx: np.ndarray | None = None) -> np.ndarray:
        """S^c(s, u) over ``idx`` (default all actions)."""
        u = np.arange(self.n_actions) if idx is None else idx
        j = t.qj[r, u]
        return np.where(np.isnan(j), self._fsum(t.qf[r], u), j)

    def _vmax(self, c: Key, w: Key) -> float:
        """Eq. 5: ``max_u S^c(w, u)`` over allowed u (q_init if w unvisited)."""
        t = self._tables.get(c)
        r = None if t is None else t.index.get(w)
        if r is None:
            return self.params.q_init
        return float(self._scores(t, r, self._allowed(w)).max())

    # ---- Eq. 3 ---------------------------------------------------------
    def act(self, command: Key, state: Key, *, afresh: bool = False) -> int:
        """Eq. 3; ``afresh``: explore as in an unvisited state (index n = 0)."""
        c, s = norm_key(command), norm_key(state)
        t = self._table(c)
        r = t.row(s)
        idx = self._allowed(s)
        sc = self._sticky(t, r, idx)
        u = self.exploration.select(sc, 0 if afresh else int(t.visits[r]), self.rng, None)
        return int(idx[u])

    def _sticky(self, t: _Rows, r: int, idx: np.ndarray) -> np.ndarray:
        """Scores over ``idx`` with the hysteresis bonus ``stick`` for the incumbent
        greedy action of (c, s); the incumbent becomes their argmax (lowest index
        among ties), so the greedy action changes only when another one is better
        by more than ``stick``."""
        sc = self._scores(t, r, idx)
        if self.params.stick > 0.0:
            inc = int(t.inc[r])
            if inc >= 0:
                pos = np.flatnonzero(idx == inc)
                if pos.size:
                    sc[pos[0]] += self.params.stick
            t.inc[r] = int(idx[int(np.argmax(sc))])
        return sc

    # ---- Eqs. 4-8 ------------------------------------------------------
    def _td(self, c: Key, s: Key, u: int, r_t: float, w: Key, achieved: bool) -> None:
        if not 0 <= u < self.n_actions:
            raise ValueError(f"action {u} not in 0..{self.n_actions - 1}")
        t = self._table(c)
        r = t.row(s)
        g = 0.0 if achieved else self.params.gamma                                    # Eq. 6: 0 once c was achieved
        target = r_t + (g * self._vmax(c, w) if g else 0.0)                    # Eqs. 4-6
        f = float(self._fsum(t.qf[r], u))
        cur = t.qj[r, u]
        if np.isnan(cur):
            cur = f
        e = target - cur                                                       # Eq. 4
        k = int(t.kj[r, u])
        p = self.params
        eta = max(p.eta_min, p.eta / (1.0 + k) ** p.eta_power) if p.eta_power else p.eta
        t.qj[r, u] = cur + eta * e                                             # Eqs. 7-8
        t.kj[r, u] = k + 1
        step = self.params.eta * (target - f) / N_LEGS                              # factored LMS
        for leg in range(N_LEGS):
            t.qf[r, leg, self._digits[leg][u]] += step
        t.visits[r] += 1
        self.real_updates += 1
        if self._since is not None:
            self._since.note(c, s, u, cur, k)

    def update(self, s: Key, u: int, w: Key, outcomes: Sequence[Outcome]) -> None:
        """One real transition ``s --u--> w`` judged for each command of ``outcomes``
        (``(command, r_t, performed)``, in order): Eqs. 4-8 with ``r_t`` (Eq. 1) and
        ``Q_virtual = 0`` if performed (Eq. 6)."""
        s, w, u = norm_key(s), norm_key(w), int(u)
        for command, r_t, performed in outcomes:
            self._td(norm_key(command), s, u, float(r_t), w, bool(performed))

    def readapt(self) -> None:
        """Restart the schedules, keep the evaluations: every pair's step size is
        back to ``eta`` (``k_su = 0``) and every state's exploration index to 0,
        so a changed body (a failed actuator) is relearned at the full rate,
        starting from what was learned before."""
        for t in self._tables.values():
            t.kj[:] = 0
            t.visits[:] = 0

    def forget_allowed(self) -> None:
        """Forget cached ``allowed_fn`` results (call when the function changed)."""
        self._allowed_cache.clear()

    # ---- sharing (services.abm.sharing) -------------------------------
    def track_learned(self) -> None:
        """Log every update from now on, for :meth:`export_learned`."""
        if self._since is None:
            self._since = LearnedSince()

    def export_learned(self) -> list:
        """What was learned since the last export (wire form: the joint entries updated,
        their counts, and the state's factored prior as its per-state part), and a fresh log."""
        rows = self._since.take() if self._since is not None else []
        for d in rows:
            t = self._tables[d.command]
            r = t.index[d.state]
            d.values = {u: float(t.qj[r, u]) for u in d.counts}
            d.extra = [float(x) for x in t.qf[r].ravel()]
        return delta_to_wire(rows)

    def check_learned(self, rows: list) -> None:
        """ValueError if ``rows`` is not a delta this learner can merge."""
        delta_from_wire(rows, self.n_actions, N_LEGS * N_OPTIONS)

    def merge_learned(self, exports: list, own: int) -> None:
        """Merge the group's exports of one exchange (:func:`~services.abm.sharing.pool_row`),
        one per robot in the run's fixed order, ``own`` the index of this learner's: the
        joint entries pooled as by one learner that made all the group's updates (the base
        of an untried entry is the prior it started from), whose counts ``k_su`` (the step
        sizes) grow by the peers' updates (the states' exploration indices stay this robot's
        own); the factored prior averaged by the state's updates. ValueError on a malformed delta, before
        anything changed."""
        n_f = N_LEGS * N_OPTIONS
        deltas = [delta_from_wire(e, self.n_actions, n_f) for e in exports]
        retention = step_retention(self.params.eta, self.params.eta_min, self.params.eta_power)
        for c, s, ds in group_rows(deltas, own):
            p = pool_row(ds, retention)
            t = self._table(norm_key(c))
            r = t.row(norm_key(s))
            for u, q in p.values.items():
                t.qj[r, u] = q
            for u, k in p.added_counts.items():
                t.kj[r, u] += k
            if p.extra is not None:
                t.qf[r] = np.asarray(p.extra).reshape(N_LEGS, N_OPTIONS)

    # ---- introspection -------------------------------------------------
    def commands(self) -> list:
        return list(self._tables)

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        """``S^c(s, :)`` for all 625 actions (q_init if the state is unvisited)."""
        t, r = find_row(self._tables, command, state)
        if r is None:
            return np.full(self.n_actions, self.params.q_init)
        return self._scores(t, r)

    def visits(self, command: Key, state: Key) -> int:
        t, r = find_row(self._tables, command, state)
        return 0 if r is None else int(t.visits[r])

    def tried(self, command: Key, state: Key) -> np.ndarray:
        """Update counts of the joint entries ``Q^c[s, :]`` (0 = untried)."""
        t, r = find_row(self._tables, command, state)
        return np.zeros(self.n_actions, dtype=np.int64) if r is None else t.kj[r].copy()

    def greedy(self, command: Key, state: Key) -> int:
        """``argmax_u S^c(s, u)`` over allowed u; lowest index among ties; no RNG use."""
        s = norm_key(state)
        q = self.evaluations(command, s)
        idx = self._allowed(s)
        if self.params.stick > 0.0:
            t = self._tables.get(norm_key(command))
            r = None if t is None else t.index.get(s)
            inc = -1 if r is None else int(t.inc[r])
            if inc >= 0:
                q[inc] += self.params.stick
        return int(idx[int(np.argmax(q[idx]))])

    def value(self, command: Key, state: Key) -> float:
        s = norm_key(state)
        return float(self.evaluations(command, s)[self._allowed(s)].max())

    def visited_states(self, command: Key) -> list:
        t = self._tables.get(norm_key(command))
        return [] if t is None else list(t.states)

    # ---- persistence ---------------------------------------------------
    def state_dict(self) -> dict:
        tables = []
        for c, t in self._tables.items():
            n = len(t.states)
            tables.append({"command": key_to_wire(c), "states": [key_to_wire(s) for s in t.states],
                           "qj": t.qj[:n].astype("<f8").tobytes(), "kj": t.kj[:n].astype("<i8").tobytes(),
                           "qf": t.qf[:n].astype("<f8").tobytes(),
                           "visits": t.visits[:n].astype("<i8").tobytes(),
                           "inc": t.inc[:n].astype("<i8").tobytes()})
        d = {"format": STATE_FORMAT, "version": STATE_VERSION, "config": self.config(),
             "n_actions": self.n_actions, "seed": self.seed,
             "rng": rng_state_to_wire(self.rng.bit_generator.state), "tables": tables,
             "stats": {"real_updates": self.real_updates}}
        if self._since is not None:
            d["since"] = self._since.state_dict()
        return d

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        """Restore :meth:`state_dict` output. With ``strict`` the saved config and seed
        must equal this learner's; otherwise this learner's parameters are kept."""
        check_saved(d, STATE_FORMAT, STATE_VERSION, self.config(), self.n_actions, self.seed, strict,
                    to_plain(HybridParams()))
        tables = {}
        for td in d["tables"]:
            states = [key_from_wire(s) for s in td["states"]]
            n = len(states)
            t = _Rows(self.n_actions, self.params.q_init / N_LEGS)
            qj = np.frombuffer(td["qj"], dtype="<f8").astype(np.float64)
            kj = np.frombuffer(td["kj"], dtype="<i8").astype(np.int64)
            qf = np.frombuffer(td["qf"], dtype="<f8").astype(np.float64)
            v = np.frombuffer(td["visits"], dtype="<i8").astype(np.int64)
            if qj.size != n * self.n_actions or kj.size != qj.size or qf.size != n * N_LEGS * N_OPTIONS \
                    or v.size != n:
                raise ValueError("table sizes do not match the number of states")
            cap = max(8, n)
            t.qj = np.full((cap, self.n_actions), np.nan)
            t.qj[:n] = qj.reshape(n, self.n_actions)
            t.kj = np.zeros((cap, self.n_actions), dtype=np.int64)
            t.kj[:n] = kj.reshape(n, self.n_actions)
            t.qf = np.full((cap, N_LEGS, N_OPTIONS), self.params.q_init / N_LEGS)
            t.qf[:n] = qf.reshape(n, N_LEGS, N_OPTIONS)
            t.visits = np.zeros(cap, dtype=np.int64)
            t.visits[:n] = v
            t.inc = np.full(cap, -1, dtype=np.int64)
            t.inc[:n] = np.frombuffer(td["inc"], dtype="<i8")
            t.states, t.index = states, {s: i for i, s in enumerate(states)}
            tables[key_from_wire(td["command"])] = t
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = rng_state_from_wire(d["rng"])
        self._tables, self.rng = tables, rng
        self.real_updates = int(d["stats"]["real_updates"])
        self._allowed_cache.clear()
        load_since(self, d)


__all__ = ["HybridLearner", "HybridParams"]

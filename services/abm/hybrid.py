"""A hybrid joint / factored TD learner for the locomotion ABM.

Same interface as :class:`services.abm.learner.TDLearner` as used by the
locomotion level (``act``, ``update_shared``, ``update_parts``, ``greedy``,
``evaluations``, ``visits``, ``visited_states``, ``weights``,
``state_dict`` / ``load_state_dict``), for joint actions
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
* Eq. 4  ``e = r_t + gamma Q_virtual - S^c(s, u*)``, r_t from Eq. 1.
* Eqs. 7-8 joint: ``Q^c[s, u*] = S^c(s, u*) + eta_su e`` with
  ``eta_su = max(eta_min, eta / (1 + k_su) ** eta_power)``, ``k_su`` the
  number of earlier updates of ``Q^c[s, u*]``. With ``eta_power = 0`` (and
  ``eta_min <= eta``) this is the paper's fixed-eta LMS rule; with
  ``eta_power = 1, eta_min = 0`` ``Q^c[s, u*]`` is the running mean of its
  TD targets (the stochastic-approximation rate, for outcomes that vary
  because the quantized state hides the exact pose).
* factored: ``e_f = r_t + gamma Q_virtual - F^c(s, u*)`` and
  ``f^c[s, leg, a_leg] += eta_f e_f / 4`` for each leg (semi-gradient LMS on
  the additive model).

What differs from the paper: the factored prior for untried pairs, the
per-pair decaying step size, and the exploration index ``n`` (``count``):
``"updates"`` counts every update of (c, s) as TDLearner does (with
``update_shared`` 4 per transition), ``"transitions"`` counts real transitions
out of s (the same for all commands), ``"commanded"`` only those made while c
was commanded (the action was chosen for c), so exploration of c in s decays
with c's own use of s.

Optional, all off by default (measured on the locomotion intact phase, seed
1, 8000 ticks, honest net-progress judge; none made real gaits):

* ``bonus`` / ``bonus_power``: directed exploration, ``act`` adds
  ``bonus / (1 + k_su) ** bonus_power`` (k_su = tries of the pair) to the
  score; bonus 5 (contact state): steps per gait 14/17/27/35 vs 35/26/38/30.
* ``replay`` (per real transition), ``replay_size``, ``replay_eta``:
  experience replay (Dyna with the sample model) of remembered transitions by
  Eqs. 4-8 on the joint table; replay 20: 36/19/31/39, costs 41-77 per step.
* ``goal_gamma``: the discount past a performed step, ``Q_virtual =
  goal_gamma max_u S^c(w, u)`` where Eq. 6 has 0 (1 = ``gamma``: the
  continuing task). With Eq. 6 the value of a step ignores the pose it leaves
  the robot in, so a policy can settle into a cycle that makes each next step
  dearly.
* ``untried_floor``: an untried pair scores ``max(F, untried_floor)`` (the
  paper's optimistic constant as a floor under the factored prior); -8:
  28/12/30/26, costs 70-141.

All randomness comes from one seeded PCG64 generator kept in
:meth:`state_dict`; restoring continues identically.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .exploration import Exploration, make_exploration
from .learner import _rng_state_from_wire, _rng_state_to_wire
from .reinforcement import ReinforcementWeights, goal_reinforcement
from .statekeys import Key, find_row, key_from_wire, key_to_wire, norm_key

STATE_FORMAT = "dacs.abm.HybridLearner"
STATE_VERSION = 1
COUNTS = ("updates", "transitions", "commanded")
N_LEGS, N_OPTIONS = 4, 5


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
    """Joint tabular TD with a learned per-leg factored prior for untried actions."""

    def __init__(
        self,
        n_actions: int = 625,
        *,
        gamma: float = 0.9,
        eta: float = 0.5,
        eta_min: float = 0.0,
        eta_power: float = 0.0,
        eta_f: float | None = None,
        q_init: float = -8.0,
        exploration: str | Mapping | Exploration | None = "random_bonus",
        exploration_params: Mapping | None = None,
        count: str = "updates",
        stick: float = 0.0,
        weights: ReinforcementWeights | Sequence[float] | Mapping | None = None,
        R_g: float = 1.0,
        seed: int = 0,
        allowed_fn: Callable[[Key], Any] | None = None,
        bonus: float = 0.0,
        bonus_power: float = 0.5,
        replay: int = 0,
        replay_size: int = 4000,
        replay_eta: float = 0.1,
        untried_floor: float | None = None,
        goal_gamma: float = 0.0,
    ):
        if n_actions != N_OPTIONS ** N_LEGS:
            raise ValueError(f"HybridLearner factors {N_LEGS} legs x {N_OPTIONS} options: n_actions must be 625")
        if not 0.0 <= gamma <= 1.0 or not 0.0 < eta <= 1.0:
            raise ValueError("need 0 <= gamma <= 1 and 0 < eta <= 1")
        if not 0.0 <= eta_min <= 1.0 or eta_power < 0:
            raise ValueError("need 0 <= eta_min <= 1 and eta_power >= 0")
        if count not in COUNTS:
            raise ValueError(f"count: expected one of {COUNTS}, got {count!r}")
        self.n_actions = n_actions
        self.gamma, self.eta, self.q_init = float(gamma), float(eta), float(q_init)
        self.eta_min, self.eta_power = float(eta_min), float(eta_power)
        self.eta_f = float(eta if eta_f is None else eta_f)
        if not 0.0 <= self.eta_f <= 1.0:
            raise ValueError("need 0 <= eta_f <= 1")
        self.exploration = make_exploration(exploration, **dict(exploration_params or {}))
        self.weights = ReinforcementWeights.coerce(weights)
        self.R_g = float(R_g)
        self.count = count
        if stick < 0:
            raise ValueError("stick must be >= 0")
        self.stick = float(stick)
        self.seed = int(seed)
        if bonus < 0 or bonus_power < 0 or replay < 0 or replay_size < 1 or not 0 < replay_eta <= 1:
            raise ValueError("need bonus, bonus_power, replay >= 0, replay_size >= 1, 0 < replay_eta <= 1")
        self.bonus, self.bonus_power = float(bonus), float(bonus_power)
        self.replay, self.replay_size, self.replay_eta = int(replay), int(replay_size), float(replay_eta)
        self.untried_floor = None if untried_floor is None else float(untried_floor)
        if not 0.0 <= goal_gamma <= 1.0:
            raise ValueError("need 0 <= goal_gamma <= 1")
        self.goal_gamma = float(goal_gamma)
        self._buf: list[tuple] = []     # replay memory: (s, u, w, r_e, r_s, ((c, achieved, r_g), ...))
        self._buf_next = 0
        self.allowed_fn = allowed_fn
        self._allowed_cache: dict[Key, np.ndarray] = {}
        u = np.arange(n_actions)
        self._digits = [(u // N_OPTIONS ** i) % N_OPTIONS for i in range(N_LEGS)]
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._tables: dict[Key, _Rows] = {}
        self.real_updates = 0

    def config(self) -> dict:
        return {"n_actions": self.n_actions, "gamma": self.gamma, "eta": self.eta,
                "eta_min": self.eta_min, "eta_power": self.eta_power, "eta_f": self.eta_f,
                "q_init": self.q_init, "exploration": self.exploration.config(), "count": self.count,
                "stick": self.stick, "weights": self.weights.to_dict(), "R_g": self.R_g, "seed": self.seed,
                "bonus": self.bonus, "bonus_power": self.bonus_power, "replay": self.replay,
                "replay_size": self.replay_size, "replay_eta": self.replay_eta,
                "untried_floor": self.untried_floor, "goal_gamma": self.goal_gamma}

    # ---- helpers -------------------------------------------------------
    def _allowed(self, s: Key) -> np.ndarray:
        a = self._allowed_cache.get(s)
        if a is None:
            if self.allowed_fn is None:
                a = np.arange(self.n_actions)
            else:
                a = np.asarray(self.allowed_fn(s))
                a = np.flatnonzero(a) if a.dtype == bool else a.astype(np.intp).ravel()
            self._allowed_cache[s] = a
        return a

    def _table(self, c: Key) -> _Rows:
        t = self._tables.get(c)
        if t is None:
            t = self._tables[c] = _Rows(self.n_actions, self.q_init / N_LEGS)
        return t

    def _fsum(self, qf: np.ndarray, u) -> np.ndarray | float:
        d = self._digits
        return qf[0, d[0][u]] + qf[1, d[1][u]] + qf[2, d[2][u]] + qf[3, d[3][u]]

    def _scores(self, t: _Rows, r: int, idx: np.ndarray | None = None) -> np.ndarray:
        """S^c(s, u) over ``idx`` (default all actions)."""
        u = np.arange(self.n_actions) if idx is None else idx
        j = t.qj[r, u]
        f = self._fsum(t.qf[r], u)
        if self.untried_floor is not None:
            f = np.maximum(f, self.untried_floor)
        return np.where(np.isnan(j), f, j)

    def _vmax(self, c: Key, w: Key) -> float:
        """Eq. 5: ``max_u S^c(w, u)`` over allowed u (q_init if w unvisited)."""
        t = self._tables.get(c)
        r = None if t is None else t.index.get(w)
        if r is None:
            return self.q_init
        return float(self._scores(t, r, self._allowed(w)).max())

    # ---- Eq. 3 ---------------------------------------------------------
    def act(self, command: Key, state: Key, afresh: bool = False) -> int:
        """Eq. 3; ``afresh``: explore as in an unvisited state (index n = 0)."""
        c, s = norm_key(command), norm_key(state)
        t = self._table(c)
        r = t.row(s)
        idx = self._allowed(s)
        sc = self._sticky(t, r, idx)
        if self.bonus > 0.0:                 # directed (count-based) exploration bonus
            sc = sc + self.bonus / (1.0 + t.kj[r, idx]) ** self.bonus_power
        u = self.exploration.select(sc, 0 if afresh else int(t.visits[r]), self.rng, None)
        return int(idx[u])

    def _sticky(self, t: _Rows, r: int, idx: np.ndarray) -> np.ndarray:
        """Scores over ``idx`` with the hysteresis bonus ``stick`` for the incumbent
        greedy action of (c, s); the incumbent becomes their argmax (lowest index
        among ties), so the greedy action changes only when another one is better
        by more than ``stick``."""
        sc = self._scores(t, r, idx)
        if self.stick > 0.0:
            inc = int(t.inc[r])
            if inc >= 0:
                pos = np.flatnonzero(idx == inc)
                if pos.size:
                    sc[pos[0]] += self.stick
            t.inc[r] = int(idx[int(np.argmax(sc))])
        return sc

    # ---- Eqs. 4-8 ------------------------------------------------------
    def _td(self, c: Key, s: Key, u: int, r_t: float, w: Key, achieved: bool, count: bool,
            replayed: bool = False) -> float:
        if not 0 <= u < self.n_actions:
            raise ValueError(f"action {u} not in 0..{self.n_actions - 1}")
        t = self._table(c)
        r = t.row(s)
        g = self.goal_gamma if achieved else self.gamma    # Eq. 6: 0 once c was achieved
        target = r_t + (g * self._vmax(c, w) if g else 0.0)                    # Eqs. 4-6
        f = float(self._fsum(t.qf[r], u))
        cur = t.qj[r, u]
        if np.isnan(cur):
            cur = f
        e = target - cur                                                       # Eq. 4
        k = int(t.kj[r, u])
        if replayed:                       # a replayed transition: fixed step, counts untouched
            t.qj[r, u] = cur + self.replay_eta * e
            return float(e)
        eta = max(self.eta_min, self.eta / (1.0 + k) ** self.eta_power) if self.eta_power else self.eta
        t.qj[r, u] = cur + eta * e                                             # Eqs. 7-8
        t.kj[r, u] = k + 1
        step = self.eta_f * (target - f) / N_LEGS                              # factored LMS
        for leg in range(N_LEGS):
            t.qf[r, leg, self._digits[leg][u]] += step
        if count:
            t.visits[r] += 1
        self.real_updates += 1
        return float(e)

    def _remember(self, item: tuple) -> None:
        if len(self._buf) < self.replay_size:
            self._buf.append(item)
        else:
            self._buf[self._buf_next] = item
        self._buf_next = (self._buf_next + 1) % self.replay_size

    def _replay(self) -> None:
        """Experience replay (Dyna with the sample model of past transitions):
        ``replay`` remembered transitions, drawn uniformly, backed up again by
        the same Eqs. 4-8 (joint table only, step ``replay_eta``)."""
        n = len(self._buf)
        if not n:
            return
        for i in self.rng.integers(n, size=self.replay):
            s, u, w, r_e, r_s, judged = self._buf[int(i)]
            for c, ach, r_g in judged:
                self._td(c, s, u, self.weights.total(r_e, r_g, r_s), w, ach, False, replayed=True)

    def _counts(self, c: Key, commanded: Key | None, first: bool) -> bool:
        if self.count == "updates":
            return True
        if self.count == "transitions":
            return first
        return commanded is None or c == commanded

    def update(self, command: Key, s: Key, u: int, r_t: float, w: Key, goal_achieved: bool) -> float:
        c, s, w = norm_key(command), norm_key(s), norm_key(w)
        return self._td(c, s, int(u), float(r_t), w, bool(goal_achieved), True)

    def update_parts(self, command: Key, s: Key, u: int, w: Key, r_e: float, r_s: float,
                     r_g: float, goal_achieved: bool) -> float:
        c, s, w = norm_key(command), norm_key(s), norm_key(w)
        e = self._td(c, s, int(u), self.weights.total(r_e, r_g, r_s), w, bool(goal_achieved), True)
        if self.replay:
            self._remember((s, int(u), w, float(r_e), float(r_s), ((c, bool(goal_achieved), float(r_g)),)))
            self._replay()
        return e

    def update_shared(self, s: Key, u: int, w: Key, r_e: float, r_s: float,
                      achieved_by: Mapping[Key, bool],
                      r_g_by: Mapping[Key, float] | None = None,
                      commanded: Key | None = None) -> dict[Key, float]:
        """One transition judged for every command in ``achieved_by``; ``commanded``
        (the command the action was chosen for) matters with ``count="commanded"``
        (None: counts for all)."""
        s, w, u = norm_key(s), norm_key(w), int(u)
        cm = None if commanded is None else norm_key(commanded)
        errors, judged = {}, []
        for i, (command, ach) in enumerate(achieved_by.items()):
            c, ach = norm_key(command), bool(ach)
            r_g = float(r_g_by[command]) if r_g_by is not None else goal_reinforcement(ach, self.R_g)
            errors[c] = self._td(c, s, u, self.weights.total(r_e, r_g, r_s), w, ach,
                                 self._counts(c, cm, i == 0))
            judged.append((c, ach, r_g))
        if self.replay:
            self._remember((s, u, w, float(r_e), float(r_s), tuple(judged)))
            self._replay()
        return errors

    def readapt(self) -> None:
        """Restart the schedules, keep the evaluations: every pair's step size is
        back to ``eta`` (``k_su = 0``) and every state's exploration index to 0,
        so a changed body (a failed actuator) is relearned at the full rate,
        starting from what was learned before."""
        for t in self._tables.values():
            t.kj[:] = 0
            t.visits[:] = 0

    # ---- introspection -------------------------------------------------
    def commands(self) -> list:
        return list(self._tables)

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        """``S^c(s, :)`` for all 625 actions (q_init if the state is unvisited)."""
        t, r = find_row(self._tables, command, state)
        if r is None:
            return np.full(self.n_actions, self.q_init)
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
        if self.stick > 0.0:
            t = self._tables.get(norm_key(command))
            r = None if t is None else t.index.get(s)
            inc = -1 if r is None else int(t.inc[r])
            if inc >= 0:
                q[inc] += self.stick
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
        return {"format": STATE_FORMAT, "version": STATE_VERSION, "config": self.config(),
                "rng": _rng_state_to_wire(self.rng.bit_generator.state), "tables": tables,
                "stats": {"real_updates": self.real_updates},
                "replay": {"next": self._buf_next, "items": [
                    [key_to_wire(s), u, key_to_wire(w), re, rs, [[key_to_wire(c), a, g] for c, a, g in j]]
                    for s, u, w, re, rs, j in self._buf]}}

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        if d.get("format") != STATE_FORMAT or d.get("version") != STATE_VERSION:
            raise ValueError(f"not a {STATE_FORMAT} v{STATE_VERSION} state: "
                             f"{d.get('format')!r} v{d.get('version')!r}")
        saved, mine = {"goal_gamma": 0.0, **d["config"]}, self.config()  # states saved before goal_gamma
        if strict:
            diff = sorted(k for k in set(saved) | set(mine) if saved.get(k) != mine.get(k))
            if diff:
                raise ValueError("config differs from the saved one in: " + ", ".join(
                    f"{k} (saved {saved.get(k)!r}, here {mine.get(k)!r})" for k in diff))
        tables = {}
        for td in d["tables"]:
            states = [key_from_wire(s) for s in td["states"]]
            n = len(states)
            t = _Rows(self.n_actions, self.q_init / N_LEGS)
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
            t.qf = np.full((cap, N_LEGS, N_OPTIONS), self.q_init / N_LEGS)
            t.qf[:n] = qf.reshape(n, N_LEGS, N_OPTIONS)
            t.visits = np.zeros(cap, dtype=np.int64)
            t.visits[:n] = v
            t.inc = np.full(cap, -1, dtype=np.int64)
            t.inc[:n] = np.frombuffer(td["inc"], dtype="<i8")
            t.states, t.index = states, {s: i for i, s in enumerate(states)}
            tables[key_from_wire(td["command"])] = t
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = _rng_state_from_wire(d["rng"])
        self._tables, self.rng = tables, rng
        self.real_updates = int(d["stats"]["real_updates"])
        rp = d.get("replay") or {"next": 0, "items": []}
        self._buf = [(key_from_wire(s), int(u), key_from_wire(w), float(re), float(rs),
                      tuple((key_from_wire(c), bool(a), float(g)) for c, a, g in j))
                     for s, u, w, re, rs, j in rp["items"]]
        self._buf_next = int(rp["next"])
        self._allowed_cache.clear()

    def clear_allowed_cache(self) -> None:
        """Forget cached ``allowed_fn`` results (call when the function changed)."""
        self._allowed_cache.clear()


__all__ = ["HybridLearner"]

"""The TD learner of an Adaptive Behaviour Module (paper Eqs. 3-9).

One action-dependent evaluation function ``Q^c[s, u]`` per command ``c``
(Eq. 9), negative valued (costs), stored sparsely: per (command, state) a
float64 row of length ``n_actions``, created on first visit and initialised to
``q_init`` (default -8: pessimistic, in keeping with the negative sign; with 0
every untried action looks best and the learner tries every action in every
state, see PAPER.md), plus the count ``n`` of real adaptations of that row
(the "index of adaption" that decays exploration).

- Eq. 3  action: ``u* = argmax_u (Q^c[s,u] + zeta)``, zeta from
  :mod:`services.abm.exploration`, optionally over allowed actions only.
- Eq. 4  TD error: ``e = gamma*Q_virtual - Q^c[s,u*] + r_t``, after ``s -> w``,
- Eq. 5  ``Q_virtual = max_u Q^c[w,u]`` if ``u*`` did not achieve the goal,
- Eq. 6  ``Q_virtual = 0`` if it did (cyclic goals: the transition is the goal),
- Eqs. 7-8 LMS update ``Q^c[s,u*] += eta*e``.  Defaults ``gamma=0.9, eta=0.5``.

Sample-efficiency options (``method``):

- ``"td"``: the paper's rule, one backup per real transition and command.
- ``"dyna"``: additionally learns a :class:`~services.abm.model.SharedModel`
  and after each real transition performs ``planning_steps`` backups of the
  same Eq. 4-8 rule on remembered transitions (expected over the model's
  outcomes), chosen by prioritized sweeping (``planning="prioritized"``: the
  largest expected change first, predecessors queued when a state's value
  moves; asynchronous DP in the spirit of Barto, Bradtke & Singh) or uniformly
  at random (``planning="random"``, classic Dyna-Q).

Independently of the method, :meth:`TDLearner.update_shared` takes one real
transition with a judgement for *every* command (``achieved_by``; e.g. the
gait drive's judgement is a pure function of the body motion) and updates all
commands' ``Q^c`` from it; with ``"dyna"`` the transition and ``r_e, r_s``
are stored once and shared, ``r_g`` / goal achieved per command.

The exploration index ``n`` of (c, s) counts real updates of ``Q^c[s, .]``, so
with :meth:`TDLearner.update_shared` it grows for every judged command.
Restrictions on actions that should also bound the ``max_u`` of Eq. 5 must be
given as ``allowed_fn`` (a pure function of the state), not only per call.

All randomness comes from one seeded PCG64 generator whose state is part of
:meth:`TDLearner.state_dict`; restoring it continues exactly as if the run had
never stopped.
"""
from __future__ import annotations

import heapq
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from .exploration import Exploration, make_exploration
from .model import SharedModel
from .reinforcement import ReinforcementWeights, goal_reinforcement
from .statekeys import Key, find_row, key_from_wire, key_to_wire, norm_key

STATE_FORMAT = "dacs.abm.TDLearner"
STATE_VERSION = 1
METHODS = ("td", "dyna")
PLANNERS = ("prioritized", "random")

Allowed = np.ndarray | Sequence[int] | None


class PolicyEntry(NamedTuple):
    action: int      # greedy action (lowest index among exact ties)
    value: float     # max_u Q^c[s, u]
    visits: int      # real adaptations of Q^c[s, .]


class _Table:
    """Sparse rows ``Q^c[s, :]`` of one command plus adaptation counts."""

    __slots__ = ("index", "states", "q", "visits", "q_init")

    def __init__(self, n_actions: int, q_init: float):
        self.index: dict[Key, int] = {}
        self.states: list[Key] = []
        self.q = np.full((8, n_actions), q_init, dtype=np.float64)
        self.visits = np.zeros(8, dtype=np.int64)
        self.q_init = q_init

    def __len__(self) -> int:
        return len(self.states)

    def row(self, s: Key) -> int:
        r = self.index.get(s)
        if r is None:
            r = len(self.states)
            if r == self.q.shape[0]:
                grow = self.q.shape[0]
                self.q = np.vstack([self.q, np.full((grow, self.q.shape[1]), self.q_init)])
                self.visits = np.concatenate([self.visits, np.zeros(grow, dtype=np.int64)])
            self.index[s] = r
            self.states.append(s)
        return r


def _rng_state_to_wire(state: dict) -> dict:
    """PCG64 state holds 128-bit ints, which msgpack cannot pack: send them as strings."""
    def conv(x):
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, int) and not isinstance(x, bool) and not -2**63 <= x < 2**63:
            return {"bigint": str(x)}
        return x
    return conv(state)


def _rng_state_from_wire(state: dict) -> dict:
    def conv(x):
        if isinstance(x, dict):
            if set(x) == {"bigint"}:
                return int(x["bigint"])
            return {k: conv(v) for k, v in x.items()}
        return x
    return conv(state)


class TDLearner:
    """Per-command action-dependent evaluations ``Q^c[s,u]`` learned by TD (Eqs. 3-9).

    Parameters: ``n_actions``; ``gamma``, ``eta`` (Eqs. 4, 7-8); ``q_init``;
    ``exploration`` (name, config dict or instance; ``exploration_params`` for a
    name); ``weights`` ``(a_e, a_g, a_s)`` of Eq. 1 for :meth:`update_parts` /
    :meth:`update_shared`; ``R_g`` for ``r_g`` derived from ``achieved_by``
    (Eq. 15); ``method`` in ``("td", "dyna")``; dyna's ``planning_steps``,
    ``planning``, ``planning_eta`` (default ``eta``), ``priority_threshold``,
    ``model_forget`` (see :class:`SharedModel`); ``seed``; ``allowed_fn``: an
    optional pure function ``state -> allowed actions`` (bool mask or index
    list) used by :meth:`act` when no ``allowed`` is given and for every
    ``max_u`` of Eq. 5 (so never-allowed actions cannot inflate values).
    """

    def __init__(
        self,
        n_actions: int = 625,
        *,
        gamma: float = 0.9,
        eta: float = 0.5,
        q_init: float = -8.0,
        exploration: str | Mapping | Exploration | None = None,
        exploration_params: Mapping | None = None,
        weights: ReinforcementWeights | Sequence[float] | Mapping | None = None,
        R_g: float = 1.0,
        method: str = "td",
        planning_steps: int = 10,
        planning: str = "prioritized",
        planning_eta: float | None = None,
        priority_threshold: float = 1e-3,
        model_forget: float = 0.05,
        seed: int = 0,
        allowed_fn: Callable[[Key], Allowed] | None = None,
    ):
        if n_actions < 1:
            raise ValueError("n_actions must be >= 1")
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")
        if planning not in PLANNERS:
            raise ValueError(f"unknown planning {planning!r}; choose one of {PLANNERS}")
        if not 0.0 <= gamma <= 1.0 or not 0.0 < eta <= 1.0:
            raise ValueError("need 0 <= gamma <= 1 and 0 < eta <= 1")
        self.n_actions = int(n_actions)
        self.gamma, self.eta, self.q_init = float(gamma), float(eta), float(q_init)
        self.exploration = make_exploration(exploration, **dict(exploration_params or {}))
        self.weights = ReinforcementWeights.coerce(weights)
        self.R_g = float(R_g)
        self.method = method
        self.planning_steps = int(planning_steps)
        self.planning = planning
        self.planning_eta = float(eta if planning_eta is None else planning_eta)
        self.priority_threshold = float(priority_threshold)
        self.model_forget = float(model_forget)
        self.seed = int(seed)
        self.allowed_fn = allowed_fn
        self._allowed_cache: dict[Key, np.ndarray | None] = {}

        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._tables: dict[Key, _Table] = {}
        self.model: SharedModel | None = (
            SharedModel(forget=self.model_forget) if method == "dyna" else None)
        self._prio: dict[tuple, tuple[float, int]] = {}
        self._heap: list[tuple[float, int, tuple]] = []
        self._counter = 0
        self.real_updates = 0
        self.planning_backups = 0

    # ---- configuration -------------------------------------------------
    def config(self) -> dict:
        return {
            "n_actions": self.n_actions, "gamma": self.gamma, "eta": self.eta,
            "q_init": self.q_init, "exploration": self.exploration.config(),
            "weights": self.weights.to_dict(), "R_g": self.R_g, "method": self.method,
            "planning_steps": self.planning_steps, "planning": self.planning,
            "planning_eta": self.planning_eta, "priority_threshold": self.priority_threshold,
            "model_forget": self.model_forget, "seed": self.seed,
        }

    def clear_allowed_cache(self) -> None:
        """Forget cached ``allowed_fn`` results (call if the function changed)."""
        self._allowed_cache.clear()

    def _norm_allowed(self, allowed: Allowed) -> np.ndarray | None:
        if allowed is None:
            return None
        a = np.asarray(allowed)
        if a.dtype == bool:
            if a.shape != (self.n_actions,):
                raise ValueError(f"allowed mask must have shape ({self.n_actions},)")
            return np.flatnonzero(a)
        a = a.astype(np.intp).ravel()
        if a.size and (a.min() < 0 or a.max() >= self.n_actions):
            raise ValueError("allowed action out of range")
        return a

    def _allowed(self, s: Key) -> np.ndarray | None:
        if self.allowed_fn is None:
            return None
        try:
            return self._allowed_cache[s]
        except KeyError:
            a = self._allowed_cache[s] = self._norm_allowed(self.allowed_fn(s))
            return a

    def _table(self, c: Key) -> _Table:
        t = self._tables.get(c)
        if t is None:
            t = self._tables[c] = _Table(self.n_actions, self.q_init)
        return t

    def _row_max(self, q: np.ndarray, allowed: np.ndarray | None) -> float:
        return float(q.max() if allowed is None else q[allowed].max())

    def _vmax(self, c: Key, w: Key) -> float:
        """``max_u Q^c[w, u]`` over allowed actions (``q_init`` if unvisited), Eq. 5."""
        t = self._tables.get(c)
        r = None if t is None else t.index.get(w)
        if r is None:
            return self.q_init
        return self._row_max(t.q[r], self._allowed(w))

    # ---- Eq. 3 ---------------------------------------------------------
    def act(self, command: Key, state: Key, allowed: Allowed = None) -> int:
        """Eq. 3: ``u* = argmax_u (Q^c[s,u] + zeta)`` over ``allowed`` (mask or index
        list; default ``allowed_fn(state)`` or all actions)."""
        c, s = norm_key(command), norm_key(state)
        t = self._table(c)
        r = t.row(s)
        idx = self._norm_allowed(allowed) if allowed is not None else self._allowed(s)
        return self.exploration.select(t.q[r], int(t.visits[r]), self.rng, idx)

    # ---- Eqs. 4-8 ------------------------------------------------------
    def _td(self, c: Key, s: Key, u: int, r_t: float, w: Key, achieved: bool) -> float:
        if not 0 <= u < self.n_actions:
            raise ValueError(f"action {u} not in 0..{self.n_actions - 1}")
        t = self._table(c)
        r = t.row(s)
        q_virtual = 0.0 if achieved else self._vmax(c, w)          # Eq. 6 / Eq. 5
        q = t.q[r]
        old_v = self._row_max(q, self._allowed(s)) if self.model is not None else 0.0
        e = self.gamma * q_virtual - q[u] + r_t                       # Eq. 4
        q[u] += self.eta * e                                          # Eqs. 7-8
        t.visits[r] += 1
        self.real_updates += 1
        if self.model is not None:
            self._value_moved(c, s, old_v)
        return float(e)

    def update(self, command: Key, s: Key, u: int, r_t: float, w: Key,
               goal_achieved: bool) -> float:
        """One real transition ``s --u--> w`` under ``command`` with total
        reinforcement ``r_t`` (Eq. 1): Eqs. 4-8; returns the TD error ``e``."""
        c, s, w, u = norm_key(command), norm_key(s), norm_key(w), int(u)
        e = self._td(c, s, u, float(r_t), w, bool(goal_achieved))
        if self.model is not None:
            self.model.observe(s, u, w)
            self.model.judge(c, s, u, w, float(r_t), bool(goal_achieved), full=True)
            self._queue_self(c, s, u)
            self._plan()
        return e

    def update_parts(self, command: Key, s: Key, u: int, w: Key, r_e: float, r_s: float,
                     r_g: float, goal_achieved: bool) -> float:
        """Like :meth:`update` with ``r_t`` from its parts (Eq. 1), so that with
        ``"dyna"`` the command-independent ``r_e, r_s`` can be shared."""
        c, s, w, u = norm_key(command), norm_key(s), norm_key(w), int(u)
        r_t = self.weights.total(r_e, r_g, r_s)
        e = self._td(c, s, u, r_t, w, bool(goal_achieved))
        if self.model is not None:
            self.model.observe(s, u, w, r_e, r_s)
            self.model.judge(c, s, u, w, float(r_g), bool(goal_achieved))
            self._queue_self(c, s, u)
            self._plan()
        return e

    def update_shared(self, s: Key, u: int, w: Key, r_e: float, r_s: float,
                      achieved_by: Mapping[Key, bool],
                      r_g_by: Mapping[Key, float] | None = None) -> dict[Key, float]:
        """One real transition judged for several commands at once: updates
        ``Q^c`` (Eqs. 1, 4-8) for every ``c`` in ``achieved_by`` (in its order).
        ``r_g`` per command from ``r_g_by``, else Eq. 15 (``0`` / ``-R_g``).
        Returns the TD error per command."""
        s, w, u = norm_key(s), norm_key(w), int(u)
        judged = []
        errors: dict[Key, float] = {}
        for command, ach in achieved_by.items():
            c, ach = norm_key(command), bool(ach)
            r_g = float(r_g_by[command]) if r_g_by is not None else goal_reinforcement(ach, self.R_g)
            errors[c] = self._td(c, s, u, self.weights.total(r_e, r_g, r_s), w, ach)
            judged.append((c, r_g, ach))
        if self.model is not None:
            self.model.observe(s, u, w, r_e, r_s)
            for c, r_g, ach in judged:
                self.model.judge(c, s, u, w, r_g, ach)
            for c, _, _ in judged:
                self._queue_self(c, s, u)
            self._plan()
        return errors

    # ---- dyna: model backups and prioritized sweeping --------------------
    def _target(self, c: Key, s: Key, u: int) -> float | None:
        """Model expectation of ``r_t + gamma*Q_virtual`` (Eqs. 1, 4-6) for (c, s, u)."""
        a = self.weights
        num = tot = 0.0
        for p, w, known, r_e, r_s, r_c, p_ach, full in self.model.outcomes(c, s, u):
            r_t = r_c if full else a.a_g * r_c + (a.a_e * r_e + a.a_s * r_s if known else 0.0)
            v = r_t
            if p_ach < 1.0:
                v += self.gamma * (1.0 - p_ach) * self._vmax(c, w)
            num += p * v
            tot += p
        return num / tot if tot > 0.0 else None

    def _push(self, key: tuple, p: float) -> None:
        if p <= self.priority_threshold:
            return
        cur = self._prio.get(key)
        if cur is not None and cur[0] >= p:
            return
        n = self._counter
        self._counter += 1
        self._prio[key] = (p, n)
        heapq.heappush(self._heap, (-p, n, key))
        if len(self._heap) > 4 * len(self._prio) + 1024:   # drop stale entries
            self._heap = [(-q, m, k) for k, (q, m) in self._prio.items()]
            heapq.heapify(self._heap)

    def _pop(self) -> tuple | None:
        while self._heap:
            _, n, key = heapq.heappop(self._heap)
            cur = self._prio.get(key)
            if cur is not None and cur[1] == n:
                del self._prio[key]
                return key
        return None

    def _queue_self(self, c: Key, s: Key, u: int) -> None:
        if self.planning != "prioritized":
            return
        t = self._tables[c]
        target = self._target(c, s, u)
        if target is not None:
            self._push((c, s, u), abs(target - t.q[t.index[s], u]))

    def _value_moved(self, c: Key, s: Key, old_v: float) -> None:
        """Queue the predecessors of ``s`` after ``max_u Q^c[s,u]`` changed."""
        if self.planning != "prioritized":
            return
        t = self._tables[c]
        dv = abs(self._row_max(t.q[t.index[s]], self._allowed(s)) - old_v)
        if dv <= 0.0:
            return
        scale = self.gamma * dv
        if scale <= self.priority_threshold:
            return
        model = self.model
        for ps, pu, prob in model.predecessors(s):
            p_ach = model.p_achieved(c, ps, pu, s)
            if p_ach is not None and p_ach < 1.0:
                self._push((c, ps, pu), scale * prob * (1.0 - p_ach))

    def _backup(self, c: Key, s: Key, u: int) -> None:
        target = self._target(c, s, u)
        if target is None:
            return
        t = self._table(c)
        r = t.row(s)
        q = t.q[r]
        old_v = self._row_max(q, self._allowed(s))
        q[u] += self.planning_eta * (target - q[u])                  # Eqs. 4, 7-8 on the model
        self.planning_backups += 1
        if self.planning == "prioritized":
            self._push((c, s, u), abs(target - q[u]))               # residual of a partial backup
        self._value_moved(c, s, old_v)

    def _plan(self) -> None:
        if self.planning == "prioritized":
            for _ in range(self.planning_steps):
                key = self._pop()
                if key is None:
                    break
                self._backup(*key)
        else:
            n = self.model.n_judged()
            if n == 0:
                return
            for _ in range(self.planning_steps):
                self._backup(*self.model.judged_at(int(self.rng.integers(n))))

    def readapt(self) -> None:
        """Restart the exploration schedule, keep the evaluations: every state's
        exploration index ``n`` is back to 0 (Eq. 3's zeta at full scale), so a
        changed body (a failed actuator) is explored afresh from what was learned.
        (The paper's eta is fixed: there is no step-size schedule to restart.)"""
        for t in self._tables.values():
            t.visits[:] = 0

    # ---- introspection -------------------------------------------------
    def commands(self) -> list:
        return list(self._tables)

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        """A copy of ``Q^c[s, :]`` (all ``q_init`` if unvisited)."""
        t, r = find_row(self._tables, command, state)
        if r is None:
            return np.full(self.n_actions, self.q_init)
        return t.q[r].copy()

    def visits(self, command: Key, state: Key) -> int:
        """Real adaptations of ``Q^c[s, .]`` so far (the exploration index ``n``)."""
        t, r = find_row(self._tables, command, state)
        return 0 if r is None else int(t.visits[r])

    def greedy(self, command: Key, state: Key, allowed: Allowed = None) -> int:
        """``argmax_u Q^c[s,u]`` without exploration; lowest index among ties; no RNG use."""
        s = norm_key(state)
        q = self.evaluations(command, s)
        idx = self._norm_allowed(allowed) if allowed is not None else self._allowed(s)
        if idx is None:
            return int(np.argmax(q))
        return int(idx[int(np.argmax(q[idx]))])

    def value(self, command: Key, state: Key) -> float:
        s = norm_key(state)
        return self._row_max(self.evaluations(command, s), self._allowed(s))

    def visited_states(self, command: Key) -> list:
        t = self._tables.get(norm_key(command))
        return [] if t is None else list(t.states)

    def policy_table(self, command: Key) -> dict[Key, PolicyEntry]:
        """``state -> PolicyEntry(greedy action, value, visits)`` over visited states."""
        t = self._tables.get(norm_key(command))
        if t is None:
            return {}
        out = {}
        for s, r in t.index.items():
            idx = self._allowed(s)
            q = t.q[r]
            u = int(np.argmax(q)) if idx is None else int(idx[int(np.argmax(q[idx]))])
            out[s] = PolicyEntry(u, float(q[u]), int(t.visits[r]))
        return out

    # ---- persistence ---------------------------------------------------
    def state_dict(self) -> dict:
        """Everything learned, plus config and RNG state, as msgpack-able plain types."""
        tables = []
        for c, t in self._tables.items():
            n = len(t)
            tables.append({
                "command": key_to_wire(c),
                "states": [key_to_wire(s) for s in t.states],
                "q": t.q[:n].astype("<f8").tobytes(),
                "visits": t.visits[:n].astype("<i8").tobytes(),
            })
        queue = [[key_to_wire(c), key_to_wire(s), u, p, n]
                 for (c, s, u), (p, n) in self._prio.items()]
        return {
            "format": STATE_FORMAT, "version": STATE_VERSION,
            "config": self.config(),
            "rng": _rng_state_to_wire(self.rng.bit_generator.state),
            "tables": tables,
            "model": None if self.model is None else self.model.state_dict(),
            "queue": {"counter": self._counter, "entries": queue},
            "stats": {"real_updates": self.real_updates,
                      "planning_backups": self.planning_backups},
        }

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        """Restore :meth:`state_dict` output. With ``strict`` the saved config must
        equal this learner's; otherwise only ``n_actions`` and ``method`` must match
        and this learner's hyperparameters are kept."""
        if d.get("format") != STATE_FORMAT or d.get("version") != STATE_VERSION:
            raise ValueError(f"not a {STATE_FORMAT} v{STATE_VERSION} state: "
                             f"{d.get('format')!r} v{d.get('version')!r}")
        saved, mine = d["config"], self.config()
        if strict:
            diff = sorted(k for k in set(saved) | set(mine) if saved.get(k) != mine.get(k))
            if diff:
                raise ValueError("config differs from the saved one in: " + ", ".join(
                    f"{k} (saved {saved.get(k)!r}, here {mine.get(k)!r})" for k in diff))
        elif saved["n_actions"] != self.n_actions or saved["method"] != self.method:
            raise ValueError("n_actions / method differ from the saved state")
        tables: dict[Key, _Table] = {}
        for td in d["tables"]:
            t = _Table(self.n_actions, self.q_init)
            states = [key_from_wire(s) for s in td["states"]]
            n = len(states)
            q = np.frombuffer(td["q"], dtype="<f8").astype(np.float64)
            v = np.frombuffer(td["visits"], dtype="<i8").astype(np.int64)
            if q.size != n * self.n_actions or v.size != n:
                raise ValueError("table sizes do not match the number of states")
            cap = max(8, n)
            t.q = np.full((cap, self.n_actions), self.q_init)
            t.q[:n] = q.reshape(n, self.n_actions)
            t.visits = np.zeros(cap, dtype=np.int64)
            t.visits[:n] = v
            t.states = states
            t.index = {s: i for i, s in enumerate(states)}
            tables[key_from_wire(td["command"])] = t
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = _rng_state_from_wire(d["rng"])
        model = None
        if self.method == "dyna":
            model = SharedModel(forget=self.model_forget)
            model.load_state_dict(d["model"])
            model.forget = self.model_forget       # (differs only with strict=False)
        prio = {(key_from_wire(c), key_from_wire(s), int(u)): (float(p), int(n))
                for c, s, u, p, n in d["queue"]["entries"]}
        self._tables, self.rng, self.model, self._prio = tables, rng, model, prio
        self._heap = [(-p, n, k) for k, (p, n) in prio.items()]
        heapq.heapify(self._heap)
        self._counter = int(d["queue"]["counter"])
        self.real_updates = int(d["stats"]["real_updates"])
        self.planning_backups = int(d["stats"]["planning_backups"])
        self._allowed_cache.clear()

    @classmethod
    def from_state_dict(cls, d: Mapping[str, Any],
                        allowed_fn: Callable[[Key], Allowed] | None = None) -> "TDLearner":
        """A new learner with the saved config and state."""
        cfg = dict(d["config"])
        learner = cls(cfg.pop("n_actions"), allowed_fn=allowed_fn, **cfg)
        learner.load_state_dict(d)
        return learner


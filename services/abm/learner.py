"""The TD learner of an Adaptive Behaviour Module (paper Eqs. 3-9).

One action-dependent evaluation function ``Q^c[s, u]`` per command ``c``
(Eq. 9), negative valued (costs), stored sparsely: per (command, state) a
float64 row of length ``n_actions``, created on first visit and initialised to
``q_init`` (default -8: pessimistic, in keeping with the negative sign; with 0
every untried action looks best and the learner tries every action in every
state, see docs/paper.md), plus the count ``n`` of real adaptations of that row
(the "index of adaption" that decays exploration).

- Eq. 3  action: ``u* = argmax_u (Q^c[s,u] + zeta)``, zeta from
  :mod:`services.abm.exploration`, optionally over allowed actions only.
- Eq. 4  TD error: ``e = gamma*Q_virtual - Q^c[s,u*] + r_t``, after ``s -> w``,
- Eq. 5  ``Q_virtual = max_u Q^c[w,u]`` if ``u*`` did not achieve the goal,
- Eq. 6  ``Q_virtual = 0`` if it did (cyclic goals: the transition is the goal),
- Eqs. 7-8 LMS update ``Q^c[s,u*] += eta*e``.  Defaults ``gamma=0.9, eta=0.5``.

The learner implements :class:`services.abm.protocol.Learner`: :meth:`TDLearner.update`
takes one real transition judged for one or several commands, each with its
total reinforcement ``r_t`` (Eq. 1, summed by the caller, the ABM) and whether
the transition performed it, and updates every judged command's ``Q^c`` in
turn. The exploration index ``n`` of (c, s) counts real updates of
``Q^c[s, .]``, so it grows for every judged command. Restrictions on actions
that should also bound the ``max_u`` of Eq. 5 must be given as ``allowed_fn``
(a pure function of the state), not only per call.

All randomness comes from one seeded PCG64 generator whose state is part of
:meth:`TDLearner.state_dict`; restoring it continues exactly as if the run had
never stopped.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from dacs_bus.params import param, to_plain, validate

from .exploration import ExplorationParams, RandomBonus
from .sharing import LearnedSince, delta_from_wire, delta_to_wire, group_rows, pool_row, step_retention
from .statekeys import Key, find_row, key_from_wire, key_to_wire, norm_key

if TYPE_CHECKING:
    from .protocol import Outcome

STATE_FORMAT = "dacs.abm.TDLearner"
STATE_VERSION = 2

Allowed = np.ndarray | Sequence[int] | None


@dataclasses.dataclass(frozen=True)
class TDParams:
    """The options of :class:`TDLearner` (the paper's rule, Eqs. 3-8)."""

    gamma: float = param(0.9, "discount gamma of Eq. 4", ge=0.0, le=1.0)
    eta: float = param(0.5, "LMS step size eta of Eqs. 7-8 (HybridLearner: a pair's first step, see eta_power)",
                       gt=0.0, le=1.0)
    trace_decay: float = param(0.0, "lambda of eligibility traces (Watkins-Peng Q(lambda) without cuts): each TD "
                                    "error also updates the pairs of earlier transitions, weighted (gamma lambda)^age, "
                                    "until the command is performed (0: the paper's TD(0))", ge=0.0, le=1.0)
    q_init: float = param(-8.0, "initial evaluation of every (state, action) pair")
    exploration: ExplorationParams = param(ExplorationParams(), "zeta of Eq. 3: a random bonus "
                                           "U(0, z0 / (1 + n / n0)) per action (services.abm.exploration)")

    def __post_init__(self) -> None:
        validate(self)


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


def rng_state_to_wire(state: dict) -> dict:
    """PCG64 state holds 128-bit ints, which msgpack cannot pack: send them as strings."""
    def conv(x):
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, int) and not isinstance(x, bool) and not -2**63 <= x < 2**63:
            return {"bigint": str(x)}
        return x
    return conv(state)


def rng_state_from_wire(state: dict) -> dict:
    def conv(x):
        if isinstance(x, dict):
            if set(x) == {"bigint"}:
                return int(x["bigint"])
            return {k: conv(v) for k, v in x.items()}
        return x
    return conv(state)


# options a saved config may name that no learner has any more, at the value that is now the rule
_RETIRED = {"eta_f": None, "count": "updates"}


def saved_config(config: Mapping[str, Any]) -> dict:
    """A saved learner config in the present layout: the exploration of a state saved
    as ``exploration = "random_bonus"`` with ``exploration_params`` becomes its table;
    retired options at the value that is now the rule are dropped (other values stay,
    and differ from any present config)."""
    c = dict(config)
    if isinstance(c.get("exploration"), str) and c["exploration"] == "random_bonus":
        c["exploration"] = {**to_plain(ExplorationParams()), **c.pop("exploration_params", {})}
    for k, v in _RETIRED.items():
        if k in c and c[k] == v:
            del c[k]
    return c


def check_saved(d: Mapping[str, Any], fmt: str, version: int, config: dict, n_actions: int, seed: int,
                strict: bool, defaults: Mapping[str, Any] | None = None) -> None:
    """Refuse a saved learner state of another format or version, of another
    ``n_actions``, or (``strict``) of another config or seed. ``defaults``: the
    parameters' defaults, which a state saved before a parameter existed had."""
    if d.get("format") != fmt or d.get("version") != version:
        raise ValueError(f"not a {fmt} v{version} state: {d.get('format')!r} v{d.get('version')!r}")
    if d["n_actions"] != n_actions:
        raise ValueError(f"n_actions differs from the saved state (saved {d['n_actions']}, here {n_actions})")
    if strict:
        saved, mine = {**(defaults or {}), **saved_config(d["config"]), "seed": d["seed"]}, {**config, "seed": seed}
        diff = sorted(k for k in set(saved) | set(mine) if saved.get(k) != mine.get(k))
        if diff:
            raise ValueError("config differs from the saved one in: " + ", ".join(
                f"{k} (saved {saved.get(k)!r}, here {mine.get(k)!r})" for k in diff))


def load_since(learner, d: Mapping[str, Any]) -> None:
    """Restore a learner's log of updates since the last export, if it was saved."""
    if "since" in d:
        learner._since = LearnedSince()
        learner._since.load_state_dict(d["since"])
    elif learner._since is not None:
        learner._since = LearnedSince()


class TDLearner:
    """Per-command action-dependent evaluations ``Q^c[s,u]`` learned by TD (Eqs. 3-9).

    ``params``: :class:`TDParams`; ``n_actions``; ``seed`` of the learner's RNG;
    ``allowed_fn``: an optional pure function ``state -> allowed actions`` (bool
    mask or index list) used by :meth:`act` when no ``allowed`` is given and for
    every ``max_u`` of Eq. 5 (so never-allowed actions cannot inflate values).
    """

    def __init__(self, params: TDParams, *, n_actions: int, seed: int,
                 allowed_fn: Callable[[Key], Allowed] | None = None):
        if not isinstance(params, TDParams):
            raise TypeError(f"params: expected TDParams, got {type(params).__name__}")
        if n_actions < 1:
            raise ValueError("n_actions must be >= 1")
        self.params = params
        self.n_actions = int(n_actions)
        self.exploration = RandomBonus(params.exploration)
        self.seed = int(seed)
        self.allowed_fn = allowed_fn
        self._allowed_cache: dict[Key, np.ndarray | None] = {}

        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._tables: dict[Key, _Table] = {}
        self.real_updates = 0
        self._since: LearnedSince | None = None  # updates since the last export (sharing on)
        self._traces: dict[Key, dict[tuple[int, int], float]] = {}  # per command: (row, action) -> trace

    # ---- configuration -------------------------------------------------
    def config(self) -> dict:
        return to_plain(self.params)

    @property
    def gamma(self) -> float:
        return self.params.gamma

    def forget_allowed(self) -> None:
        """Forget cached ``allowed_fn`` results (call when the function changed)."""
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
            t = self._tables[c] = _Table(self.n_actions, self.params.q_init)
        return t

    def _row_max(self, q: np.ndarray, allowed: np.ndarray | None) -> float:
        return float(q.max() if allowed is None else q[allowed].max())

    def _vmax(self, c: Key, w: Key) -> float:
        """``max_u Q^c[w, u]`` over allowed actions (``q_init`` if unvisited), Eq. 5."""
        t = self._tables.get(c)
        r = None if t is None else t.index.get(w)
        if r is None:
            return self.params.q_init
        return self._row_max(t.q[r], self._allowed(w))

    # ---- Eq. 3 ---------------------------------------------------------
    def act(self, command: Key, state: Key, *, afresh: bool = False, allowed: Allowed = None) -> int:
        """Eq. 3: ``u* = argmax_u (Q^c[s,u] + zeta)`` over ``allowed`` (mask or index
        list; default ``allowed_fn(state)`` or all actions); ``afresh``: explore as in
        an unvisited state (exploration index n = 0)."""
        c, s = norm_key(command), norm_key(state)
        t = self._table(c)
        r = t.row(s)
        idx = self._norm_allowed(allowed) if allowed is not None else self._allowed(s)
        return self.exploration.select(t.q[r], 0 if afresh else int(t.visits[r]), self.rng, idx)

    # ---- Eqs. 4-8 ------------------------------------------------------
    def _td(self, c: Key, s: Key, u: int, r_t: float, w: Key, achieved: bool) -> None:
        if not 0 <= u < self.n_actions:
            raise ValueError(f"action {u} not in 0..{self.n_actions - 1}")
        t = self._table(c)
        r = t.row(s)
        q_virtual = 0.0 if achieved else self._vmax(c, w)          # Eq. 6 / Eq. 5
        q = t.q[r]
        base = float(q[u])
        e = self.params.gamma * q_virtual - base + r_t                       # Eq. 4
        q[u] += self.params.eta * e                                          # Eqs. 7-8
        t.visits[r] += 1
        self.real_updates += 1
        if self._since is not None:
            self._since.note(c, s, u, base, 0)
        if self.params.trace_decay:
            self._trace(c, t, r, u, e, achieved)

    def _trace(self, c: Key, t: _Table, r: int, u: int, e: float, achieved: bool) -> None:
        """Eligibility traces: the TD error e of this transition also moves the pairs of
        the command's earlier transitions (since it was last performed), each by its
        step size times e times its trace (gamma lambda)^age; then this pair joins the
        traces (replacing: trace 1) and all decay by gamma lambda. A performed command
        ends the episode: its traces are cleared (Eq. 6 cuts the return there)."""
        traces = self._traces.setdefault(c, {})
        for (rr, uu), z in traces.items():
            if (rr, uu) != (r, u):
                t.q[rr, uu] += self.params.eta * z * e
        if achieved:
            traces.clear()
            return
        decay = self.params.gamma * self.params.trace_decay
        traces[(r, u)] = 1.0
        for key in [k for k, z in traces.items() if z * decay < 1e-3]:
            del traces[key]
        for key in traces:
            traces[key] *= decay

    def update(self, s: Key, u: int, w: Key, outcomes: Sequence[Outcome]) -> None:
        """One real transition ``s --u--> w`` judged for each command of ``outcomes``
        (``(command, r_t, performed)``, in order): Eqs. 4-8 on ``Q^c`` with ``r_t``
        (Eq. 1) and ``Q_virtual = 0`` if performed (Eq. 6)."""
        s, w, u = norm_key(s), norm_key(w), int(u)
        for command, r_t, performed in outcomes:
            self._td(norm_key(command), s, u, float(r_t), w, bool(performed))

    def readapt(self) -> None:
        """Restart the exploration schedule, keep the evaluations: every state's
        exploration index ``n`` is back to 0 (Eq. 3's zeta at full scale), so a
        changed body (a failed actuator) is explored afresh from what was learned;
        the traces of the transitions before are dropped.
        (The paper's eta is fixed: there is no step-size schedule to restart.)"""
        for t in self._tables.values():
            t.visits[:] = 0
        self._traces.clear()

    # ---- sharing (services.abm.sharing) -------------------------------
    def track_learned(self) -> None:
        """Log every update from now on, for :meth:`export_learned`."""
        if self.params.trace_decay:
            raise ValueError("learner.trace_decay: sharing logs single updates; traces (trace_decay > 0) "
                             "cannot be shared")
        if self._since is None:
            self._since = LearnedSince()

    def export_learned(self) -> list:
        """What was learned since the last export (wire form), and a fresh log."""
        rows = self._since.take() if self._since is not None else []
        for d in rows:
            t = self._tables[d.command]
            q = t.q[t.index[d.state]]
            d.values = {u: float(q[u]) for u in d.counts}
        return delta_to_wire(rows)

    def check_learned(self, rows: list) -> None:
        """ValueError if ``rows`` is not a delta this learner can merge."""
        delta_from_wire(rows, self.n_actions, 0)

    def merge_learned(self, exports: list, own: int) -> None:
        """Merge the group's exports of one exchange (:func:`~services.abm.sharing.pool_row`),
        one per robot in the run's fixed order, ``own`` the index of this learner's.
        ValueError on a malformed delta, before anything changed."""
        deltas = [delta_from_wire(e, self.n_actions, 0) for e in exports]
        retention = step_retention(self.params.eta)
        for c, s, ds in group_rows(deltas, own):
            p = pool_row(ds, retention)
            t = self._table(norm_key(c))
            r = t.row(norm_key(s))
            for u, q in p.values.items():
                t.q[r, u] = q

    # ---- introspection -------------------------------------------------
    def commands(self) -> list:
        return list(self._tables)

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        """A copy of ``Q^c[s, :]`` (all ``q_init`` if unvisited)."""
        t, r = find_row(self._tables, command, state)
        if r is None:
            return np.full(self.n_actions, self.params.q_init)
        return t.q[r].copy()

    def visits(self, command: Key, state: Key) -> int:
        """Real adaptations of ``Q^c[s, .]`` so far (the exploration index ``n``)."""
        t, r = find_row(self._tables, command, state)
        return 0 if r is None else int(t.visits[r])

    def greedy(self, command: Key, state: Key, *, allowed: Allowed = None) -> int:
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
        d = {
            "format": STATE_FORMAT, "version": STATE_VERSION,
            "config": self.config(), "n_actions": self.n_actions, "seed": self.seed,
            "traces": [[key_to_wire(c), [[r, u, z] for (r, u), z in tr.items()]] for c, tr in self._traces.items()],
            "rng": rng_state_to_wire(self.rng.bit_generator.state),
            "tables": tables,
            "stats": {"real_updates": self.real_updates},
        }
        if self._since is not None:
            d["since"] = self._since.state_dict()
        return d

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        """Restore :meth:`state_dict` output. With ``strict`` the saved config and seed
        must equal this learner's; otherwise only ``n_actions`` must match and this
        learner's parameters are kept."""
        check_saved(d, STATE_FORMAT, STATE_VERSION, self.config(), self.n_actions, self.seed, strict,
                    to_plain(TDParams()))
        tables: dict[Key, _Table] = {}
        for td in d["tables"]:
            t = _Table(self.n_actions, self.params.q_init)
            states = [key_from_wire(s) for s in td["states"]]
            n = len(states)
            q = np.frombuffer(td["q"], dtype="<f8").astype(np.float64)
            v = np.frombuffer(td["visits"], dtype="<i8").astype(np.int64)
            if q.size != n * self.n_actions or v.size != n:
                raise ValueError("table sizes do not match the number of states")
            cap = max(8, n)
            t.q = np.full((cap, self.n_actions), self.params.q_init)
            t.q[:n] = q.reshape(n, self.n_actions)
            t.visits = np.zeros(cap, dtype=np.int64)
            t.visits[:n] = v
            t.states = states
            t.index = {s: i for i, s in enumerate(states)}
            tables[key_from_wire(td["command"])] = t
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = rng_state_from_wire(d["rng"])
        self._tables, self.rng = tables, rng
        self._traces = {key_from_wire(c): {(int(r), int(u)): float(z) for r, u, z in tr}
                        for c, tr in d.get("traces", [])}
        self.real_updates = int(d["stats"]["real_updates"])
        self._allowed_cache.clear()
        load_since(self, d)

    @classmethod
    def from_state_dict(cls, d: Mapping[str, Any],
                        allowed_fn: Callable[[Key], Allowed] | None = None) -> "TDLearner":
        """A new learner with the saved config and state."""
        learner = cls(TDParams(**d["config"]), n_actions=d["n_actions"], seed=d["seed"], allowed_fn=allowed_fn)
        learner.load_state_dict(d)
        return learner

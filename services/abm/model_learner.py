"""A model-based learner for ABMs with few states: a learned semi-Markov model, planned.

(An experiment, measured and not kept: docs/hierarchy.md, "Tried and not kept".)

Implements :class:`services.abm.protocol.Learner` (``learner_kind = "model"``).
One cost-to-go ``Q^c[s, u]`` per command (Eq. 9), the action of Eq. 3, the
target of Eq. 4 with ``Q_virtual`` of Eq. 5, 0 where the transition performed
the command (Eq. 6); instead of one LMS step per transition (Eqs. 7-8), ``Q^c``
is the fixed point of those targets averaged over a model of the own transitions,

    Q^c[s, u] = (R[s, u] + gamma * sum_w W[s, u, w] * max_u' Q^c[w, u']) / N[s, u]

found by value iteration after each update (Dyna with full sweeps). Before a
pair takes in a transition its weights are multiplied by ``forget``.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from dacs_bus.params import param, to_plain

from .exploration import STRATEGIES, make_exploration
from .learner import Allowed, check_params, check_saved, rng_state_from_wire, rng_state_to_wire
from .statekeys import Key, find_row, key_from_wire, key_to_wire, norm_key

if TYPE_CHECKING:
    from .protocol import Outcome

STATE_FORMAT, STATE_VERSION = "dacs.abm.ModelLearner", 1


@dataclasses.dataclass(frozen=True)
class ModelParams:
    gamma: float = param(1.0, "discount per own transition", ge=0.0, le=1.0)
    q_init: float = param(0.0, "the evaluation of an untried (state, action) pair")
    forget: float = param(0.9, "the weight a pair's earlier transitions keep when it takes in a new one",
                          gt=0.0, le=1.0)
    sweeps: int = param(300, "value-iteration sweeps at most per update (warm-started)", ge=1)
    tolerance: float = param(1e-3, "value iteration stops when no evaluation moved more than this", gt=0.0)
    exploration: str = param("random_bonus", "the exploration term zeta of Eq. 3", choices=tuple(STRATEGIES))
    exploration_params: dict = param({}, "the exploration's parameters")

    def __post_init__(self) -> None:
        check_params(self)
        make_exploration(self.exploration, **self.exploration_params)


class _Model:
    __slots__ = ("index", "states", "n", "r", "w", "q", "visits", "dirty", "n_actions", "q_init")

    def __init__(self, n_actions: int, q_init: float, cap: int = 8):
        self.index: dict[Key, int] = {}
        self.states: list[Key] = []
        self.n_actions, self.q_init = n_actions, q_init
        self.n = np.zeros((cap, n_actions))
        self.r = np.zeros((cap, n_actions))
        self.w = np.zeros((cap, n_actions, cap))
        self.q = np.full((cap, n_actions), q_init)
        self.visits = np.zeros(cap, dtype=np.int64)
        self.dirty = False

    def __len__(self) -> int:
        return len(self.states)

    def row(self, s: Key) -> int:
        i = self.index.get(s)
        if i is None:
            i = len(self.states)
            cap = self.n.shape[0]
            if i == cap:
                grow = lambda a, fill=0.0: np.concatenate([a, np.full((cap,) + a.shape[1:], fill)])  # noqa: E731
                self.n, self.r, self.q = grow(self.n), grow(self.r), grow(self.q, self.q_init)
                self.visits = np.concatenate([self.visits, np.zeros(cap, dtype=np.int64)])
                w = np.zeros((2 * cap, self.n_actions, 2 * cap))
                w[:cap, :, :cap] = self.w
                self.w = w
            self.index[s] = i
            self.states.append(s)
        return i


class ModelLearner:
    def __init__(self, params: ModelParams, *, n_actions: int, seed: int,
                 allowed_fn: Callable[[Key], Allowed] | None = None):
        self.params, self.n_actions, self.seed = params, int(n_actions), int(seed)
        self.gamma, self.q_init = params.gamma, params.q_init
        self.exploration = make_exploration(params.exploration, **params.exploration_params)
        self.allowed_fn = allowed_fn
        self._allowed_cache: dict[Key, np.ndarray | None] = {}
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._models: dict[Key, _Model] = {}
        self.real_updates = 0

    def config(self) -> dict:
        return to_plain(self.params)

    def forget_allowed(self) -> None:
        self._allowed_cache.clear()
        for m in self._models.values():
            m.dirty = True

    def _allowed(self, s: Key) -> np.ndarray | None:
        if self.allowed_fn is None:
            return None
        if s not in self._allowed_cache:
            a = self.allowed_fn(s)
            a = None if a is None else np.asarray(a)
            self._allowed_cache[s] = None if a is None else (np.flatnonzero(a) if a.dtype == bool
                                                              else a.astype(np.intp).ravel())
        return self._allowed_cache[s]

    def _mask(self, m: _Model) -> np.ndarray:
        mask = np.zeros((len(m), self.n_actions))
        if self.allowed_fn is not None:
            for i, s in enumerate(m.states):
                a = self._allowed(s)
                if a is not None:
                    mask[i] = -np.inf
                    mask[i, a] = 0.0
        return mask

    def _model(self, c: Key) -> _Model:
        m = self._models.get(c)
        if m is None:
            m = self._models[c] = _Model(self.n_actions, self.q_init)
        return m

    def _solve(self, m: _Model) -> None:
        if not m.dirty:
            return
        k, a = len(m), self.n_actions
        n, r, w = m.n[:k], m.r[:k], m.w[:k, :, :k].reshape(k * a, k)
        tried = n > 0
        safe = np.where(tried, n, 1.0)
        mask = self._mask(m)
        q = m.q[:k].copy()
        p = self.params
        for _ in range(p.sweeps):
            v = (q + mask).max(axis=1)
            new = np.where(tried, (r + p.gamma * (w @ v).reshape(k, a)) / safe, self.q_init)
            moved = float(np.abs(new - q).max()) if k else 0.0
            q = new
            if moved <= p.tolerance:
                break
        m.q[:k] = q
        m.dirty = False

    def act(self, command: Key, state: Key, *, afresh: bool = False) -> int:
        c, s = norm_key(command), norm_key(state)
        m = self._model(c)
        i = m.row(s)
        self._solve(m)
        return self.exploration.select(m.q[i], 0 if afresh else int(m.visits[i]), self.rng, self._allowed(s))

    def greedy(self, command: Key, state: Key) -> int:
        s = norm_key(state)
        q = self.evaluations(command, s)
        idx = self._allowed(s)
        return int(np.argmax(q)) if idx is None else int(idx[int(np.argmax(q[idx]))])

    def update(self, s: Key, u: int, w: Key, outcomes: Sequence[Outcome], commanded: Key | None = None) -> None:
        s, w, u = norm_key(s), norm_key(w), int(u)
        f = self.params.forget
        for command, r_t, performed in outcomes:
            m = self._model(norm_key(command))
            i = m.row(s)
            j = m.row(w)
            m.n[i, u] = f * m.n[i, u] + 1.0
            m.r[i, u] = f * m.r[i, u] + float(r_t)
            m.w[i, u] *= f
            if not performed:
                m.w[i, u, j] += 1.0
            m.visits[i] += 1
            m.dirty = True
            self.real_updates += 1

    def readapt(self) -> None:
        for m in self._models.values():
            m.visits[:] = 0

    def _no_sharing(self, *_a, **_k):
        raise ValueError("learner_kind 'model' does not share")

    track_learned = export_learned = check_learned = merge_learned = _no_sharing

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        m, i = find_row(self._models, command, state)
        if i is None:
            return np.full(self.n_actions, self.q_init)
        self._solve(m)
        return m.q[i].copy()

    def visits(self, command: Key, state: Key) -> int:
        m, i = find_row(self._models, command, state)
        return 0 if i is None else int(m.visits[i])

    def visited_states(self, command: Key) -> list:
        m = self._models.get(norm_key(command))
        return [] if m is None else list(m.states)

    def state_dict(self) -> dict:
        models = []
        for c, m in self._models.items():
            k = len(m)
            models.append({"command": key_to_wire(c), "states": [key_to_wire(s) for s in m.states],
                           "n": m.n[:k].astype("<f8").tobytes(), "r": m.r[:k].astype("<f8").tobytes(),
                           "w": m.w[:k, :, :k].astype("<f8").tobytes(), "q": m.q[:k].astype("<f8").tobytes(),
                           "visits": m.visits[:k].astype("<i8").tobytes(), "dirty": m.dirty})
        return {"format": STATE_FORMAT, "version": STATE_VERSION, "config": self.config(),
                "n_actions": self.n_actions, "seed": self.seed,
                "rng": rng_state_to_wire(self.rng.bit_generator.state), "models": models,
                "stats": {"real_updates": self.real_updates}}

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        check_saved(d, STATE_FORMAT, STATE_VERSION, self.config(), self.n_actions, self.seed, strict)
        models, a = {}, self.n_actions
        for md in d["models"]:
            states = [key_from_wire(s) for s in md["states"]]
            k = len(states)
            m = _Model(a, self.q_init, cap=max(8, k))
            arr = lambda key, shape, dt="<f8": np.frombuffer(md[key], dtype=dt).reshape(shape)  # noqa: E731
            m.n[:k], m.r[:k], m.q[:k] = arr("n", (k, a)), arr("r", (k, a)), arr("q", (k, a))
            m.w[:k, :, :k] = arr("w", (k, a, k))
            m.visits[:k] = arr("visits", (k,), "<i8")
            m.states, m.index, m.dirty = states, {s: i for i, s in enumerate(states)}, bool(md["dirty"])
            models[key_from_wire(md["command"])] = m
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = rng_state_from_wire(d["rng"])
        self._models, self.rng = models, rng
        self.real_updates = int(d["stats"]["real_updates"])
        self._allowed_cache.clear()

"""Sharing what robots learn: the pure merge of evaluations and their update counts.

A robot's learner records what it learned since the last exchange
(:class:`LearnedSince`); at an exchange every robot of a group publishes that
*delta*, and each merges the deltas of all (its own included) into its tables
with :func:`pool_row`.

**The rule: pool as one learner that made all the group's updates.** For one
evaluation ``Q^c[s, u]`` updated ``k_j`` times by robot j since the last exchange,
from its value ``b_j`` (with ``K_j`` earlier updates) to ``q_j``: a learner's step sizes
``eta_i`` (the i-th update's, Eqs. 7-8) make ``q_j = rho_j b_j + (1 - rho_j) m_j``, with
``rho_j = prod_{i=K_j}^{K_j+k_j-1} (1 - eta_i)`` what is left of ``b_j`` and ``m_j`` the
weighted mean of robot j's TD targets. The merge keeps the base for what one learner
making all ``n = sum_j k_j`` updates would keep of it:

    m         = sum_j k_j m_j / n,   b = sum_j k_j b_j / n,   K = min_j K_j
    Q^c[s, u] = rho b + (1 - rho) m,  rho = prod_{i=K}^{K+n-1} (1 - eta_i)
    k^c[s, u] += sum_j k_j - k_own                    (the pair's update count)

a pair no robot updated keeps its value. With the running-mean step ``eta_i = 1/(1+i)``
this is exact: the pooled value is the mean of every target of the group. The average
``sum_j k_j q_j / sum_j k_j`` of federated averaging (Woo, Joshi & Chi, ICML 2023) is
the case of one exchange from scratch; from a base with many updates behind it, it
moves the value only as far as one robot's steps do, whatever the number of robots, so
N robots would only cut the noise of one robot's learning, not its time (measured:
docs/collective.md). The robots of a group share ``b`` and ``K`` (they merged the same
deltas); after a fault or a restart they can differ, hence the means.

**The exploration index n^c[s] stays each robot's own**: each robot explores as it would
alone (the behaviour policies of federated Q-learning are the agents' own), from the
group's evaluations. With the peers' visits added to it, a group explored a state, all
told, only as much as one robot, and small groups settled where one robot does
(measured: docs/collective.md).

**Why deltas, not whole tables.** Averaging whole tables weighted by their
cumulative counts, and adding the counts, counts the shared history again at
every exchange: after one exchange every robot's count of a pair holds the
others' updates too, so at the next one they would be added once per robot
(the count of N robots grows as N^k, step sizes collapse). A
delta counts each update once, by the robot that made it, so after an exchange
each robot's count is the honest number of updates the group made of that pair
(the step-size schedule then goes on as for one learner that made them all).
Robots that start alike and merge the same deltas hold the same evaluations and
counts after every exchange, which is also how a newcomer that merges from the start
(``join_phase``) holds the collective's when it joins.

The wire form (:func:`delta_to_wire`, :func:`delta_from_wire`) is plain
msgpack data: a list of rows ``[command, state, actions, values, counts,
bases, before, updates, extra]`` (per action its value now, its updates
since the exchange, its value and update count before them); ``extra`` is a
per-state part averaged by ``updates`` (the hybrid learner's factored prior: a
prior for untried actions, moved by every transition of the state), [] if none.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from .statekeys import Key, key_from_wire, key_to_wire


@dataclass
class RowDelta:
    """What one robot learned of ``Q^c[s, .]`` since the last exchange."""

    command: Key
    state: Key
    counts: dict[int, int] = field(default_factory=dict)  # action -> its updates since the exchange
    values: dict[int, float] = field(default_factory=dict)  # action -> its value now (filled at export)
    bases: dict[int, float] = field(default_factory=dict)  # action -> its value before those updates
    before: dict[int, int] = field(default_factory=dict)  # action -> its update count before them
    updates: int = 0  # TD updates of the row (weights ``extra``)
    extra: list[float] = field(default_factory=list)  # a per-state part, pooled by ``updates``


class LearnedSince:
    """A learner's log of its updates since the last export: per (command, state),
    the updated actions with their counts, and the updates of the row."""

    def __init__(self) -> None:
        self.rows: dict[tuple[Key, Key], RowDelta] = {}

    def note(self, command: Key, state: Key, action: int, base: float, before: int) -> None:
        """One TD update of ``Q^command[state, action]`` from the value ``base`` after
        ``before`` earlier updates."""
        d = self.rows.get((command, state))
        if d is None:
            d = self.rows[(command, state)] = RowDelta(command, state)
        if action not in d.counts:
            d.bases[action], d.before[action] = float(base), int(before)
        d.counts[action] = d.counts.get(action, 0) + 1
        d.updates += 1

    def take(self) -> list[RowDelta]:
        """The rows logged, in order of first update, and a fresh log."""
        rows, self.rows = list(self.rows.values()), {}
        return rows

    # persistence (the log is part of a checkpoint: a resumed robot shares what it had learned)
    def state_dict(self) -> list:
        return [[key_to_wire(d.command), key_to_wire(d.state),
                 [[u, k, d.bases[u], d.before[u]] for u, k in d.counts.items()], d.updates]
                for d in self.rows.values()]

    def load_state_dict(self, rows: Sequence) -> None:
        self.rows = {}
        for row in rows:
            if len(row) != 4 or any(len(e) != 4 for e in row[2]):
                raise ValueError("the saved log of updates since the last exchange has no bases "
                                 "(saved by an older version): resume without it")
            c, s, counts, updates = row
            d = RowDelta(key_from_wire(c), key_from_wire(s), {int(u): int(k) for u, k, _, _ in counts},
                         bases={int(u): float(b) for u, _, b, _ in counts},
                         before={int(u): int(n) for u, _, _, n in counts},
                         updates=int(updates))
            self.rows[(d.command, d.state)] = d


@dataclass
class Pooled:
    """The merged row of a group: new values of the pairs anyone updated, the counts
    the others added (to add to one's own), and the pooled per-state part."""

    values: dict[int, float]
    added_counts: dict[int, int]
    extra: list[float] | None  # None: nobody updated the row's per-state part


Retention = Callable[[int, int], float]


def pool_row(deltas: Sequence[tuple[bool, RowDelta]], retention: Retention) -> Pooled:
    """Merge the deltas of one (command, state) row: ``(is_own, delta)`` per robot of the
    group, in an order fixed for the run (the same for every robot: the sums' order fixes
    the floats, so every robot and every host gets the same numbers). ``retention(K, k)``:
    the learner's ``prod_{i=K}^{K+k-1} (1 - eta_i)``, what k updates after K leave of a
    value (module doc)."""
    by_u: dict[int, list[RowDelta]] = {}
    added: dict[int, int] = {}
    ex: list[tuple[int, list[float]]] = []
    for mine, d in deltas:
        for u, k in d.counts.items():
            if k <= 0:
                continue
            by_u.setdefault(u, []).append(d)
            if not mine:
                added[u] = added.get(u, 0) + k
        if d.updates > 0 and d.extra:
            if ex and len(d.extra) != len(ex[0][1]):
                raise ValueError(f"row {d.command!r}/{d.state!r}: per-state parts of different lengths")
            ex.append((d.updates, d.extra))
    values = {u: _pool_value(u, by_u[u], retention) for u in sorted(by_u)}
    extra = None if not ex else [_mean([(k, e[i]) for k, e in ex]) for i in range(len(ex[0][1]))]
    return Pooled(values, added, extra)


def _pool_value(u: int, ds: list[RowDelta], retention: Retention) -> float:
    """``rho b + (1 - rho) m`` of the module doc for action ``u`` (one robot: its value, exactly)."""
    if len(ds) == 1:
        return float(ds[0].values[u])
    n = sum(d.counts[u] for d in ds)
    m = b = 0.0
    for d in ds:
        k, base, q = d.counts[u], d.bases[u], d.values[u]
        rho = retention(d.before[u], k)
        m += k * ((q - rho * base) / (1.0 - rho) if rho < 1.0 else q)
        b += k * base
    rho = retention(min(d.before[u] for d in ds), n)
    return rho * (b / n) + (1.0 - rho) * (m / n)


def _mean(pairs: list[tuple[int, float]]) -> float:
    """The mean of the values weighted by the counts (one value: itself, exactly)."""
    if len(pairs) == 1:
        return float(pairs[0][1])
    return sum(k * x for k, x in pairs) / sum(k for k, _ in pairs)


def step_retention(eta: float, eta_min: float = 0.0, eta_power: float = 0.0) -> Retention:
    """``retention`` for the step sizes ``eta_i = max(eta_min, eta / (1 + i) ** eta_power)``,
    or the fixed ``eta`` if ``eta_power = 0`` (the paper's rule)."""
    def retention(K: int, k: int) -> float:
        if not eta_power:
            return (1.0 - eta) ** k
        if eta_min >= eta:
            return (1.0 - eta_min) ** k
        rho = 1.0
        for i in range(K, K + k):
            step = eta / (1.0 + i) ** eta_power
            if step <= eta_min:  # from here on the floor: closed form
                return rho * (1.0 - eta_min) ** (K + k - i)
            rho *= 1.0 - step
        return rho
    return retention


def group_rows(exports: Sequence[Sequence[RowDelta]], own: int):
    """Per (command, state), in order of first appearance over ``exports`` (one list of
    deltas per robot of the group, in the run's fixed order; ``own``: this robot's index):
    (command, state, [(is_own, delta), ...] in the robots' order)."""
    rows: dict[tuple, list] = {}
    for i, deltas in enumerate(exports):
        for d in deltas:
            rows.setdefault((d.command, d.state), []).append((i == own, d))
    for (c, s), ds in rows.items():
        yield c, s, ds


# ---- the wire form -----------------------------------------------------------

def delta_to_wire(rows: Iterable[RowDelta]) -> list:
    out = []
    for d in rows:
        us = list(d.counts)
        out.append([key_to_wire(d.command), key_to_wire(d.state), us, [float(d.values[u]) for u in us],
                    [int(d.counts[u]) for u in us], [float(d.bases[u]) for u in us], [int(d.before[u]) for u in us],
                    int(d.updates), [float(x) for x in d.extra]])
    return out


def _int(v, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError(f"{what}: expected an integer >= 0, got {v!r}")
    return v


def _num(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{what}: expected a finite number, got {v!r}")
    return float(v)


def delta_from_wire(rows, n_actions: int, extra_len: int) -> list[RowDelta]:
    """Rows of a peer's delta, checked (ValueError naming the row and field): actions
    in ``0..n_actions-1``, finite values, counts >= 0, ``extra`` of ``extra_len``
    numbers (or empty)."""
    if not isinstance(rows, list):
        raise ValueError(f"delta: expected a list of rows, got {type(rows).__name__}")
    out = []
    for i, r in enumerate(rows):
        if not isinstance(r, list) or len(r) != 9:
            raise ValueError(f"delta row {i}: expected [command, state, actions, values, counts, bases, before, "
                             f"updates, extra]")
        c, s, us, qs, ks, bs, ns, updates, extra = r
        if not all(isinstance(x, list) for x in (us, qs, ks, bs, ns)) \
                or not len(us) == len(qs) == len(ks) == len(bs) == len(ns):
            raise ValueError(f"delta row {i}: actions, values, counts, bases and before: expected lists of "
                             f"one length")
        d = RowDelta(key_from_wire(c), key_from_wire(s), updates=_int(updates, f"delta row {i} updates"))
        for u, q, k, b, n in zip(us, qs, ks, bs, ns):
            u = _int(u, f"delta row {i} action")
            if u >= n_actions:
                raise ValueError(f"delta row {i}: action {u} not in 0..{n_actions - 1}")
            d.counts[u] = _int(k, f"delta row {i} count")
            d.values[u] = _num(q, f"delta row {i} value")
            d.bases[u] = _num(b, f"delta row {i} base")
            d.before[u] = _int(n, f"delta row {i} before")
        if not isinstance(extra, list) or len(extra) not in (0, extra_len):
            raise ValueError(f"delta row {i}: extra: expected {extra_len} numbers or none")
        d.extra = [_num(x, f"delta row {i} extra") for x in extra]
        out.append(d)
    return out


def same_faults(a: Sequence, b: Sequence) -> bool:
    """Whether two faults readings name the same failed actuators (order aside)."""
    return sorted((int(x[0]), str(x[1])) for x in a) == sorted((int(x[0]), str(x[1])) for x in b)


__all__ = ["RowDelta", "LearnedSince", "Pooled", "pool_row", "step_retention", "group_rows", "delta_to_wire", "delta_from_wire",
           "same_faults"]

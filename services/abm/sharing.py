"""Sharing what robots learn: the pure merge of evaluations and visit counts.

A robot's learner records what it learned since the last exchange
(:class:`LearnedSince`); at an exchange every robot of a group publishes that
*delta*, and each merges the deltas of all (its own included) into its tables
with :func:`pool_row`.

**The rule** (Woo, Joshi & Chi, ICML 2023, federated tabular Q-learning: each
pair averaged with weights by the agents' visits of it since the last
synchronisation). For one evaluation ``Q^c[s, u]`` updated ``k_j`` times by
robot j since the last exchange, ending at its value ``q_j``:

    Q^c[s, u]  = sum_j k_j q_j / sum_j k_j            (over the robots with k_j > 0)
    k^c[s, u] += sum_j k_j - k_own                    (the pair's update count)
    n^c[s]    += sum_j n_j - n_own                    (the state's exploration index)

a pair no robot updated keeps its value. Each q_j already holds the common
value of the last exchange plus robot j's own steps from it, so the average
needs no copy of that common value.

**Why deltas, not whole tables.** Averaging whole tables weighted by their
cumulative counts, and adding the counts, counts the shared history again at
every exchange: after one exchange every robot's count of a pair holds the
others' updates too, so at the next one they would be added once per robot
(the count of N robots grows as N^k, exploration and step sizes collapse). A
delta counts each update once, by the robot that made it, so after an exchange
each robot's count is the honest number of updates the group made of that pair
(the step-size schedule ``eta / (1 + k)`` then treats the pooled value as the
mean of that many targets, and exploration decays with the group's visits).
Robots that start alike and merge the same deltas hold the same tables after
every exchange, which is also how a newcomer that merges from the start
(``join_phase``) holds the collective's table when it joins.

The wire form (:func:`delta_to_wire`, :func:`delta_from_wire`) is plain
msgpack data: a list of rows ``[command, state, actions, values, counts,
visits, updates, extra]``; ``extra`` is a per-state part pooled by
``updates`` (the hybrid learner's factored prior), [] if none.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from .statekeys import Key, key_from_wire, key_to_wire


@dataclass
class RowDelta:
    """What one robot learned of ``Q^c[s, .]`` since the last exchange."""

    command: Key
    state: Key
    counts: dict[int, int] = field(default_factory=dict)  # action -> its updates since the exchange
    values: dict[int, float] = field(default_factory=dict)  # action -> its value now (filled at export)
    visits: int = 0   # growth of the state's exploration index
    updates: int = 0  # TD updates of the row (weights ``extra``)
    extra: list[float] = field(default_factory=list)  # a per-state part, pooled by ``updates``


class LearnedSince:
    """A learner's log of its updates since the last export: per (command, state),
    the updated actions with their counts, the visits and updates of the row."""

    def __init__(self) -> None:
        self.rows: dict[tuple[Key, Key], RowDelta] = {}

    def note(self, command: Key, state: Key, action: int, visited: bool) -> None:
        """One TD update of ``Q^command[state, action]``; ``visited``: it counted in
        the state's exploration index."""
        d = self.rows.get((command, state))
        if d is None:
            d = self.rows[(command, state)] = RowDelta(command, state)
        d.counts[action] = d.counts.get(action, 0) + 1
        d.updates += 1
        d.visits += bool(visited)

    def take(self) -> list[RowDelta]:
        """The rows logged, in order of first update, and a fresh log."""
        rows, self.rows = list(self.rows.values()), {}
        return rows

    # persistence (the log is part of a checkpoint: a resumed robot shares what it had learned)
    def state_dict(self) -> list:
        return [[key_to_wire(d.command), key_to_wire(d.state), [[u, k] for u, k in d.counts.items()], d.visits,
                 d.updates] for d in self.rows.values()]

    def load_state_dict(self, rows: Sequence) -> None:
        self.rows = {}
        for c, s, counts, visits, updates in rows:
            d = RowDelta(key_from_wire(c), key_from_wire(s), {int(u): int(k) for u, k in counts},
                         visits=int(visits), updates=int(updates))
            self.rows[(d.command, d.state)] = d


@dataclass
class Pooled:
    """The merged row of a group: new values of the pairs anyone updated, the counts
    the others added (to add to one's own), and the pooled per-state part."""

    values: dict[int, float]
    added_counts: dict[int, int]
    added_visits: int
    extra: list[float] | None  # None: nobody updated the row's per-state part


def pool_row(deltas: Sequence[tuple[bool, RowDelta]]) -> Pooled:
    """Merge the deltas of one (command, state) row: ``(is_own, delta)`` per robot of the
    group, in an order fixed for the run (the same for every robot: the sums' order fixes
    the floats, so every robot and every host gets the same numbers)."""
    by_u: dict[int, list[tuple[int, float]]] = {}
    added: dict[int, int] = {}
    added_visits = 0
    ex: list[tuple[int, list[float]]] = []
    for mine, d in deltas:
        for u, k in d.counts.items():
            if k <= 0:
                continue
            by_u.setdefault(u, []).append((k, d.values[u]))
            if not mine:
                added[u] = added.get(u, 0) + k
        if not mine:
            added_visits += d.visits
        if d.updates > 0 and d.extra:
            if ex and len(d.extra) != len(ex[0][1]):
                raise ValueError(f"row {d.command!r}/{d.state!r}: per-state parts of different lengths")
            ex.append((d.updates, d.extra))
    values = {u: _mean(by_u[u]) for u in sorted(by_u)}
    extra = None if not ex else [_mean([(k, e[i]) for k, e in ex]) for i in range(len(ex[0][1]))]
    return Pooled(values, added, added_visits, extra)


def _mean(pairs: list[tuple[int, float]]) -> float:
    """The mean of the values weighted by the counts (one value: itself, exactly)."""
    if len(pairs) == 1:
        return float(pairs[0][1])
    return sum(k * x for k, x in pairs) / sum(k for k, _ in pairs)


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
                    [int(d.counts[u]) for u in us], int(d.visits), int(d.updates), [float(x) for x in d.extra]])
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
        if not isinstance(r, list) or len(r) != 8:
            raise ValueError(f"delta row {i}: expected [command, state, actions, values, counts, visits, "
                             f"updates, extra]")
        c, s, us, qs, ks, visits, updates, extra = r
        if not (isinstance(us, list) and isinstance(qs, list) and isinstance(ks, list)) \
                or not len(us) == len(qs) == len(ks):
            raise ValueError(f"delta row {i}: actions, values and counts: expected lists of one length")
        d = RowDelta(key_from_wire(c), key_from_wire(s), visits=_int(visits, f"delta row {i} visits"),
                     updates=_int(updates, f"delta row {i} updates"))
        for u, q, k in zip(us, qs, ks):
            u = _int(u, f"delta row {i} action")
            if u >= n_actions:
                raise ValueError(f"delta row {i}: action {u} not in 0..{n_actions - 1}")
            d.counts[u] = _int(k, f"delta row {i} count")
            d.values[u] = _num(q, f"delta row {i} value")
        if not isinstance(extra, list) or len(extra) not in (0, extra_len):
            raise ValueError(f"delta row {i}: extra: expected {extra_len} numbers or none")
        d.extra = [_num(x, f"delta row {i} extra") for x in extra]
        out.append(d)
    return out


def same_faults(a: Sequence, b: Sequence) -> bool:
    """Whether two faults readings name the same failed actuators (order aside)."""
    return sorted((int(x[0]), str(x[1])) for x in a) == sorted((int(x[0]), str(x[1])) for x in b)


__all__ = ["RowDelta", "LearnedSince", "Pooled", "pool_row", "group_rows", "delta_to_wire", "delta_from_wire",
           "same_faults"]

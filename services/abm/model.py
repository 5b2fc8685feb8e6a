"""A learned transition model shared across commands (for the ``"dyna"`` method).

One real transition ``s --u--> w`` tells us two kinds of thing:

- **shared** (command independent): that ``(s, u)`` led to ``w``, and the
  environment- and sensor-based reinforcements ``r_e``, ``r_s`` of Eq. 1;
- **per command** ``c``: whether the transition achieved ``c`` (Eq. 5 vs Eq. 6)
  and its goal-based reinforcement ``r_g`` (Eq. 15). Only the level above can
  judge this, so a command that was not judged on ``(s, u, w)`` has no
  per-command record for it and cannot be planned on there.

Both parts are kept as exponentially forgotten empirical statistics per
``(s, u)``: every new observation multiplies the weights of the older ones by
``1 - forget``. ``forget=0`` keeps plain counts (a stationary stochastic
model), ``forget=1`` keeps only the last outcome (the deterministic last-seen
model of Dyna-Q); values in between track a changing world (e.g. an actuator
malfunction) while still averaging noise (memory about ``1/forget``
observations). Entries whose weight falls below ``prune`` are dropped.

Measured on the sparse-goal toy ring (:mod:`services.abm.toy`, 6 states, 8
actions, 8 seeds, 2 commands judged together, epsilon-greedy(1, 50); a
"malfunction" moves the forward action of two states after 5000 ticks):
ticks to relearn both cycles were 2391 (one seed not within 3000) with
``forget=0``, 245 with 0.02, 118 with 0.05, 57 with 0.2,
21 with 1 (plain TD: 18). With 20 % of actions slipping (no effect) the
greedy policy was right in 99.8-99.9 % of ticks for ``forget`` 0.02-0.05,
98 % for 0.2, 61 % for 1 (plain TD 96-97.5 %). The learner's default is 0.05.

A per-command record normally stores ``r_g`` (the shared ``r_e, r_s`` are
added at planning time); a record made from a plain total ``r_t`` (no parts
known) stores ``r_t`` itself with ``full=True``. Do not mix both kinds of
update on one learner for the same transitions: the last record wins.
"""
from __future__ import annotations

from collections.abc import Iterator

from .statekeys import Key, key_from_wire, key_to_wire

# index of fields in the per-outcome lists
_W, _WR, _RE, _RS = 0, 1, 2, 3          # shared: weight, reward weight, mean r_e, mean r_s
_CW, _CR, _CA, _CF = 0, 1, 2, 3         # command: weight, mean r (r_g, or r_t if full), mean achieved, full


class _Node:
    __slots__ = ("out", "total", "cmd")

    def __init__(self):
        self.out: dict[Key, list] = {}
        self.total = 0.0
        self.cmd: dict[Key, dict[Key, list]] = {}


class SharedModel:
    """``(s, u) -> w`` statistics shared by all commands, plus per-command judgements."""

    def __init__(self, forget: float = 0.05, prune: float = 1e-6):
        if not 0.0 <= forget <= 1.0:
            raise ValueError("forget must be in [0, 1]")
        self.forget, self.prune = float(forget), float(prune)
        self._nodes: dict[tuple, _Node] = {}
        self._preds: dict[Key, dict[tuple, None]] = {}   # w -> ordered set of (s, u)
        self._judged: list[tuple] = []                   # (c, s, u) in order first judged
        self._judged_set: set[tuple] = set()

    # ---- recording -----------------------------------------------------
    def _decay(self, table: dict, wfield: int, extra: tuple[int, ...] = ()) -> list:
        """Multiply weights by (1-forget); return keys that fell below prune."""
        keep = 1.0 - self.forget
        dead = []
        for k, e in table.items():
            e[wfield] *= keep
            for f in extra:
                e[f] *= keep
            if e[wfield] < self.prune:
                dead.append(k)
        return dead

    def observe(self, s: Key, u: int, w: Key, r_e: float | None = None,
                r_s: float | None = None) -> None:
        """Record the shared part of a real transition (``r_e``/``r_s`` may be unknown)."""
        su = (s, u)
        node = self._nodes.get(su)
        if node is None:
            node = self._nodes[su] = _Node()
        for dead_w in self._decay(node.out, _W, (_WR,)):
            del node.out[dead_w]
            for tab in node.cmd.values():
                tab.pop(dead_w, None)
            preds = self._preds.get(dead_w)
            if preds is not None:
                preds.pop(su, None)
                if not preds:
                    del self._preds[dead_w]
        e = node.out.get(w)
        if e is None:
            e = node.out[w] = [0.0, 0.0, 0.0, 0.0]
            self._preds.setdefault(w, {})[su] = None
        e[_W] += 1.0
        if r_e is not None and r_s is not None:
            e[_WR] += 1.0
            e[_RE] += (float(r_e) - e[_RE]) / e[_WR]
            e[_RS] += (float(r_s) - e[_RS]) / e[_WR]
        node.total = sum(x[_W] for x in node.out.values())

    def judge(self, c: Key, s: Key, u: int, w: Key, r: float, achieved: bool,
              full: bool = False) -> None:
        """Record command ``c``'s judgement of ``(s, u, w)`` (call after :meth:`observe`)."""
        su = (s, u)
        node = self._nodes[su]
        tab = node.cmd.get(c)
        if tab is None:
            tab = node.cmd[c] = {}
        for dead_w in self._decay(tab, _CW):
            del tab[dead_w]
        e = tab.get(w)
        if e is None:
            e = tab[w] = [0.0, 0.0, 0.0, False]
        e[_CW] += 1.0
        e[_CR] += (float(r) - e[_CR]) / e[_CW]
        e[_CA] += ((1.0 if achieved else 0.0) - e[_CA]) / e[_CW]
        e[_CF] = bool(full)
        key = (c, s, u)
        if key not in self._judged_set:
            self._judged_set.add(key)
            self._judged.append(key)

    # ---- queries -------------------------------------------------------
    def __len__(self) -> int:
        return len(self._nodes)

    def n_judged(self) -> int:
        return len(self._judged)

    def judged_at(self, i: int) -> tuple:
        return self._judged[i]

    def outcomes(self, c: Key, s: Key, u: int) -> Iterator[tuple]:
        """For command ``c`` at ``(s, u)``: ``(p, w, r_shared_known, r_e, r_s, r_c, p_achieved,
        full)`` over outcomes ``w`` that ``c`` has judged; ``p`` is the (unnormalised)
        shared transition weight."""
        node = self._nodes.get((s, u))
        if node is None:
            return
        tab = node.cmd.get(c)
        if not tab:
            return
        for w, ce in tab.items():
            se = node.out.get(w)
            if se is None:
                continue
            yield se[_W], w, se[_WR] > 0.0, se[_RE], se[_RS], ce[_CR], ce[_CA], ce[_CF]

    def predecessors(self, w: Key) -> Iterator[tuple]:
        """``(s, u, p(w | s, u))`` for every remembered ``(s, u)`` that led to ``w``."""
        for su in self._preds.get(w, ()):
            node = self._nodes[su]
            yield su[0], su[1], node.out[w][_W] / node.total

    def p_achieved(self, c: Key, s: Key, u: int, w: Key) -> float | None:
        node = self._nodes.get((s, u))
        if node is None or c not in node.cmd or w not in node.cmd[c]:
            return None
        return node.cmd[c][w][_CA]

    def transition_probs(self, s: Key, u: int) -> dict:
        """Estimated ``P(w | s, u)`` (shared across commands)."""
        node = self._nodes.get((s, u))
        if node is None:
            return {}
        return {w: e[_W] / node.total for w, e in node.out.items()}

    # ---- persistence ---------------------------------------------------
    def state_dict(self) -> dict:
        nodes = []
        for (s, u), n in self._nodes.items():
            nodes.append([
                key_to_wire(s), u,
                [[key_to_wire(w), *e] for w, e in n.out.items()],
                [[key_to_wire(c), [[key_to_wire(w), *e] for w, e in tab.items()]]
                 for c, tab in n.cmd.items()],
            ])
        preds = [[key_to_wire(w), [[key_to_wire(s), u] for (s, u) in sus]]
                 for w, sus in self._preds.items()]
        judged = [[key_to_wire(c), key_to_wire(s), u] for (c, s, u) in self._judged]
        return {"forget": self.forget, "prune": self.prune, "nodes": nodes,
                "preds": preds, "judged": judged}

    def load_state_dict(self, d: dict) -> None:
        self.forget, self.prune = float(d["forget"]), float(d["prune"])
        self._nodes = {}
        for s, u, out, cmd in d["nodes"]:
            n = _Node()
            for w, *e in out:
                n.out[key_from_wire(w)] = [float(x) for x in e]
            for c, tab in cmd:
                n.cmd[key_from_wire(c)] = {
                    key_from_wire(w): [float(a), float(b), float(x), bool(f)]
                    for w, a, b, x, f in tab}
            n.total = sum(x[_W] for x in n.out.values())
            self._nodes[(key_from_wire(s), int(u))] = n
        self._preds = {key_from_wire(w): {(key_from_wire(s), int(u)): None for s, u in sus}
                       for w, sus in d["preds"]}
        self._judged = [(key_from_wire(c), key_from_wire(s), int(u)) for c, s, u in d["judged"]]
        self._judged_set = set(self._judged)

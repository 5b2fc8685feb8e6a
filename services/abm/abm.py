"""The Adaptive Behaviour Module (paper Fig. 3): one class that every adaptive level uses.

An ABM holds what the paper's Fig. 3 shows:

* the classification of the level's own sensor vector into a state (Eq. 2;
  ideal or ART2-A, :mod:`services.abm.classifier`);
* one evaluation function per command, in its learner (:class:`~services.abm.protocol.Learner`;
  Eq. 9);
* Eq. 1, ``r_t = a_e r_e + a_g r_g + a_s r_s``: r_g from the judgement of the
  level above, r_e from the level below's reports (or, at the bottom, from the
  level's own actuator effort), r_s from the level's own pain sensors;
* the action choice (Eq. 3) and the TD update (Eqs. 4-8), its checkpoint
  (:meth:`state_dict`) and the policy query (:meth:`policy`).

**Own transitions (semi-Markov).** The lockstep shows an ABM every tick, but
it decides and learns only at its own transitions. A transition that started
in state s with action u lasts until the classified state changes, the level
below has performed the command u ``below_steps`` times (the level's own
judge of the level below says so), the level above judged the command
performed, or ``max_ticks`` pass; meanwhile the ABM repeats u. Its reinforcement is the sum of r_t over
its ticks, and the TD update (Eq. 4) discounts once per own transition:
``e = r_t(s -> w) + gamma * Q_virtual(w) - Q(s, u)``. Per transition rather
than per tick, because an evaluation then counts the level's own decisions,
and the cost the level minimises is already the sum over the ticks (a longer
transition costs more), so per-tick discounting would only make the
evaluation depend on the level below's speed; and with one-tick transitions
(the locomotion ABM, ``max_ticks = 1``) it is exactly the paper's rule.

**Timing.** :meth:`sense` runs in a level's ``step`` at tick t (the action
must go out at once); :meth:`judged` in its ``learn``, once the above's
judgement of the transition into t is in. A transition that ended at t is
learned there, so the action of t is chosen on the evaluations before that
update: a one-tick delay, the same in one process or many.

**Learning from every command.** With ``learn_all_commands`` and a judgement
that carries a verdict and an r_g for every command (``verdicts``,
``goals``), one transition updates every command's evaluation function (the
same Eqs. 4-8 off-policy; each command keeps its own Q^c). **Shaping:** a
judge may also send its potential per command (``potentials``: Phi before
and after each tick); with ``shaping = w`` the learner (not the trace) sees,
once per own transition, ``r_g + w * (gamma * Phi(end) - Phi(start))``, Phi(start)
the potential before the transition's first tick and Phi(end) after its last
(potential-based with the transition's own discount, so the best policy is
unchanged; applied per tick instead, a multi-tick transition would collect
``(gamma - 1) * Phi`` every tick, a bias toward low potentials).

**A state per command** (``per_command_states``): the command is an input of
the ABM (Fig. 3), and it may choose what the level senses, e.g. which target's
bearing a navigator classifies (``seek_food`` the smell, ``seek_door_k`` the k-th
doorway). The state is then a tuple of one state per command; the ABM decides,
and ends its transitions, on the commanded command's state, and learns each
command's evaluations on that command's own states before and after, so one
transition still teaches every command (``learn_all_commands``).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from dacs_bus.params import param

from .classifier import make_classifier
from .learners import learner_params, make_learner
from .protocol import Outcome
from .reinforcement import ReinforcementWeights
from .sharing import same_faults
from .statekeys import key_from_wire, key_to_wire

STATE_FORMAT, STATE_VERSION = "dacs.abm.ABM", 1
Mirror = Callable[[Any, int, Any, tuple], Iterable[tuple]]


@dataclass(frozen=True)
class ABMParams:
    """The knobs of an ABM that every adaptive level shares."""
    weights: ReinforcementWeights = param(ReinforcementWeights(), "Eq. 1's relative importances a_e, a_g, a_s")
    learner_kind: Literal["hybrid", "td"] = param(
        "td", "'td': the paper's rule (Eqs. 3-8); 'hybrid': the joint table with a learned per-leg prior "
        "for untried actions (625 leg actions only)")
    learner: Mapping | Any = param({}, "the learner's parameters (learner.* below); a table changes the keys "
                                        "it names of the level's defaults, in its tables too (those of another "
                                        "learner_kind's own)")
    classifier: Literal["ideal", "art2a"] = param("ideal", "state classification (Eq. 2)")
    learn_all_commands: bool = param(True, "learn every command's evaluations from each transition, where "
                                           "the judge gives a verdict for each")
    max_ticks: int = param(1, "the longest own transition, in ticks", ge=1)
    below_steps: int = param(1, "an own transition ends once the level below has performed the command "
                                "this many times", ge=1)
    shaping: float = param(0.0, "weight of the judge's shaping potentials (0: off)", ge=0)
    readapt_on_fault: bool = param(False, "when the faults reading changes, restart the learner's "
                                          "step-size and exploration schedules, keeping its evaluations")
    frozen: bool = param(False, "act greedily on the learned evaluations and learn nothing")

    def __post_init__(self) -> None:
        """``learner`` parsed into ``learner_kind``'s parameter dataclass, over the level's
        own defaults (its ``learner`` field's default) when it uses its default kind."""
        fields = {f.name: f for f in dataclasses.fields(self)}
        table, default = self.learner, fields["learner"].default_factory()
        if isinstance(table, Mapping):
            mine = self.learner_kind == fields["learner_kind"].default
            table = _over(default, table) if mine else {} if table == default else table
        object.__setattr__(self, "learner", learner_params(self.learner_kind, table))


def _over(default: Mapping, table: Mapping) -> dict:
    """``table`` over ``default``, key by key, and so within a table both have
    (``learner.exploration.z0`` changes z0 and keeps the default's n0)."""
    return {**default, **{k: _over(default[k], v) if isinstance(v, Mapping) and isinstance(default.get(k), Mapping)
                          else v for k, v in table.items()}}


@dataclass
class _Open:
    """The transition in progress: from state s by action u under command c."""
    tick: int
    s: Any
    u: int
    command: int
    ticks: int = 0
    below_steps: int = 0  # how often the level below performed u in it
    r_e: float = 0.0
    r_s: float = 0.0
    r_g: list = field(default_factory=list)       # per command: sum of (shaped) r_g; [commanded] without verdicts
    performed: list = field(default_factory=list)  # per command: judged performed in this transition
    phi: list = field(default_factory=list)        # per command: the judge's potential at its start (shaping)
    phi_end: list = field(default_factory=list)    # ... and at its end


class ABM:
    """Classifier, evaluation functions, Eq. 1 and the semi-Markov TD rule."""

    def __init__(self, params: ABMParams, *, n_commands: int, n_actions: int, seed: int,
                 allowed_fn: Callable[[Any], Any] | None = None, mirror_fn: Mirror | None = None,
                 per_command_states: bool = False):
        self.p = params
        self.per_command = bool(per_command_states)
        self.n_commands, self.n_actions = int(n_commands), int(n_actions)
        self.weights = params.weights
        self.shaping = params.shaping      # the potentials' weight (a level may calibrate it)
        self.learner = make_learner(params.learner_kind, params.learner, n_actions=n_actions, seed=seed,
                                    allowed_fn=allowed_fn)
        self.classifier = make_classifier(params.classifier)
        self.mirror_fn = mirror_fn
        self.open: _Open | None = None     # the transition in progress
        self.ended: _Open | None = None    # the one that ended at this tick, awaiting the judgement
        self.w: Any = None                 # the state sensed at this tick
        self.faults: list = []
        self.sealed: list | None = None    # sharing on: [faults, delta] learned under earlier faults

    # ---- per tick --------------------------------------------------------
    def view(self, w: Any, command: int) -> Any:
        """Command ``command``'s state of the level's state ``w`` (``w`` itself
        unless ``per_command_states``)."""
        return w[command] if self.per_command else w

    def classify(self, x: Sequence) -> Any:
        return self.classifier(x)

    def faults_changed(self, faults: list) -> bool:
        """The body's faults reading; on a change, readapt (``readapt_on_fault``) and
        forget the allowed actions (they may depend on it). Returns whether it changed."""
        faults = [list(f) for f in faults]
        if faults == self.faults:
            return False
        if self.sealed is not None:  # what was learned under the old faults is shared as such
            self.sealed.append([self.faults, self.learner.export_learned()])
        if self.p.readapt_on_fault and not self.p.frozen:
            self.learner.readapt()
        self.faults = faults
        self.learner.forget_allowed()
        return True

    def sense(self, tick: int, command: int, w: Any, r_e: float, r_s: float, *,
              continuous: bool = True, below_done: bool = False) -> int:
        """Tick t: the move into t cost (r_e, r_s) and led to state ``w``; the
        action for t (the same as before unless the own transition ended).
        ``continuous``: the move into t follows the last tick (no restart, no
        reset of the body); ``below_done``: the level below performed its command."""
        if not 0 <= command < self.n_commands:
            raise ValueError(f"command {command} not in 0..{self.n_commands - 1}")
        self.w, self.ended = w, None
        o = self.open
        if o is not None and (not continuous or o.tick + o.ticks != tick - 1):
            o = self.open = None  # a gap: nothing to learn from
        if o is not None:
            o.ticks += 1
            o.r_e += r_e
            o.r_s += r_s
            o.below_steps += bool(below_done)
            if (o.ticks >= self.p.max_ticks or self.view(w, o.command) != self.view(o.s, o.command)
                    or o.below_steps >= self.p.below_steps or command != o.command):
                self.ended, o = o, None
        if o is None:
            v = self.view(w, command)
            u = self.learner.greedy(command, v) if self.p.frozen else self.learner.act(command, v)
            self.open = _Open(tick, w, int(u), command)
        return self.open.u

    def judged(self, r_g: float, performed: bool, verdicts: Sequence[bool] = (), goals: Sequence[float] = (),
               potentials: Sequence[Sequence[float]] = ()) -> None:
        """The above's judgement of the move into this tick (Eq. 15): learn from the
        transition that ended here (or from the one in progress, if the command was
        performed)."""
        o = self.ended or self.open
        if o is None or (self.ended is None and o.ticks == 0):
            return  # the move into this tick belongs to no transition (a restart)
        every = self.p.learn_all_commands and len(verdicts) == self.n_commands and len(goals) == self.n_commands
        if every:
            if len(o.r_g) != self.n_commands:
                o.r_g, o.performed = [0.0] * self.n_commands, [False] * self.n_commands
            for c in range(self.n_commands):
                o.r_g[c] += goals[c]
                o.performed[c] = o.performed[c] or bool(verdicts[c])
            if self.shaping and len(potentials) == self.n_commands:
                if not o.phi:  # Phi at the transition's start: before its first judged tick
                    o.phi = [float(b) for b, _ in potentials]
                o.phi_end = [float(a) for _, a in potentials]
        else:
            if not o.r_g:
                o.r_g, o.performed = [0.0], [False]
            o.r_g[0] += float(r_g)
            o.performed[0] = o.performed[0] or bool(performed)
        if self.ended is None and (performed or (every and any(verdicts))):
            self.ended = o  # the command (or another) was performed: the transition ends here
            self.open = _Open(o.tick + o.ticks, self.w, o.u, o.command)
        if self.ended is not None:
            self._learn(self.ended, every)
            self.ended = None

    def _learn(self, o: _Open, every: bool) -> None:
        if self.p.frozen:
            return
        wt = self.weights
        if every:
            r_g = list(o.r_g)
            if o.phi:  # potential-based shaping, once per own transition: w (gamma Phi(end) - Phi(start))
                g, k = self.learner.gamma, self.shaping
                r_g = [x + k * (g * a - b) for x, b, a in zip(r_g, o.phi, o.phi_end)]
            outcomes = tuple(Outcome(c, wt.total(o.r_e, r_g[c], o.r_s), o.performed[c])
                             for c in range(self.n_commands))
        else:
            outcomes = (Outcome(o.command, wt.total(o.r_e, o.r_g[0], o.r_s), o.performed[0]),)
        if self.per_command:  # each command on its own states
            for out in outcomes:
                self._update(o.s[out.command], o.u, self.w[out.command], (out,), every)
        else:
            self._update(o.s, o.u, self.w, outcomes, every)

    def _update(self, s: Any, u: int, w: Any, outcomes: tuple, every: bool) -> None:
        self.learner.update(s, u, w, outcomes)
        if self.mirror_fn is not None and every:
            for s_, u_, w_, outs in self.mirror_fn(s, u, w, outcomes):
                self.learner.update(s_, u_, w_, outs)

    # ---- sharing with other robots (services.abm.sharing) ----------------
    def share_enable(self) -> None:
        """From now on, log what is learned, per faults reading, for :meth:`share_export`."""
        self.learner.track_learned()
        if self.sealed is None:
            self.sealed = []

    def share_export(self) -> list:
        """What was learned since the last export, as segments ``[faults, delta]``: one
        per faults reading it was learned under (a fault in between seals the first)."""
        segments = self.sealed + [[self.faults, self.learner.export_learned()]]
        self.sealed = []
        return segments

    def share_check(self, segments) -> None:
        """ValueError if ``segments`` (a peer's :meth:`share_export`) is malformed."""
        if not isinstance(segments, list):
            raise ValueError("share: expected a list of segments [faults, delta]")
        for seg in segments:
            if not (isinstance(seg, list) and len(seg) == 2 and isinstance(seg[0], list)
                    and all(isinstance(f, list) and len(f) == 2 for f in seg[0])):
                raise ValueError("share: expected segments [faults, delta], faults a list of [leg, direction]")
            self.learner.check_learned(seg[1])

    def share_merge(self, exports: list, own: int) -> None:
        """Merge the exports of one exchange, one per robot in the run's fixed order
        (``own``: this ABM's index). Only segments learned under this ABM's faults
        reading are taken in: a robot with other failed actuators learns other limping
        gaits, and theirs would only pull these evaluations off; what it learned before
        its faults changed is in its table already (shared history)."""
        def mine(segments) -> list:
            rows = []
            for seg in segments:
                if not (isinstance(seg, list) and len(seg) == 2 and isinstance(seg[0], list)):
                    raise ValueError("share: expected segments [faults, delta]")
                if same_faults(seg[0], self.faults):
                    rows.extend(seg[1])
            return rows
        self.learner.merge_learned([mine(e) for e in exports], own)

    # ---- introspection and persistence -----------------------------------
    def policy(self, commands: Sequence[str], state: Any = None,
               label: Callable[[int], Any] = int) -> dict:
        """Greedy actions, their values and visits: one state, or every visited one."""
        out = {}
        for c, name in enumerate(commands):
            states = [state] if state is not None else self.learner.visited_states(c)
            rows = []
            for s in states:
                q = self.learner.evaluations(c, s)
                g = self.learner.greedy(c, s)
                rows.append({"state": list(s) if isinstance(s, tuple) else s, "greedy": label(g),
                             "value": float(q[g]), "visits": self.learner.visits(c, s),
                             **({"q": [float(x) for x in q]} if state is not None else {})})
            out[name] = rows
        return out

    def state_dict(self) -> dict:
        def tr(o: _Open | None):
            return None if o is None else [o.tick, key_to_wire(o.s), o.u, o.command, o.ticks, o.r_e, o.r_s,
                                           list(o.r_g), list(o.performed), list(o.phi), list(o.phi_end), o.below_steps]
        d = {"format": STATE_FORMAT, "version": STATE_VERSION, "learner": self.learner.state_dict(),
             "classifier": self.classifier.state_dict(), "open": tr(self.open), "faults": self.faults}
        if self.sealed is not None:
            d["sealed"] = self.sealed
        return d

    def load_state_dict(self, state: dict) -> None:
        if state.get("format") != STATE_FORMAT or state.get("version") != STATE_VERSION:
            raise ValueError(f"not a {STATE_FORMAT} v{STATE_VERSION} state: {state.get('format')!r} "
                             f"v{state.get('version')!r}")
        self.learner.load_state_dict(state["learner"])
        self.classifier.load_state_dict(state["classifier"])
        o = state.get("open")
        self.open = None if o is None else _Open(
            int(o[0]), key_from_wire(o[1]), int(o[2]), int(o[3]), ticks=int(o[4]), r_e=float(o[5]),
            r_s=float(o[6]), r_g=[float(x) for x in o[7]], performed=[bool(x) for x in o[8]],
            phi=[float(x) for x in o[9]], phi_end=[float(x) for x in o[10]], below_steps=int(o[11]))
        self.ended = None
        self.faults = [list(f) for f in state.get("faults", [])]
        if "sealed" in state:
            self.sealed = list(state["sealed"])
        self.learner.forget_allowed()

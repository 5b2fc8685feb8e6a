"""An adaptive level: a level plugin built on one :class:`~services.abm.abm.ABM`.

A new adaptive level says only what is its own (``services/levels/navigation.py``
is the example, about 150 lines):

* ``commands``: what the level above may command it; ``actions``: what it
  sends down (the commands of the level below), or, at the bottom, the
  number of actuator actions (:meth:`n_actions`, :meth:`output`);
* ``Params``: a frozen dataclass of its parameters that extends
  :class:`~services.abm.abm.ABMParams` (the knobs every ABM has), declared
  with ``dacs_bus.params.param``;
* :meth:`observe`: its own sensor vector from the readings (the ABM
  classifies it into a state; with ``command_states`` one vector per command,
  the command choosing what the level senses); :meth:`pain`: r_s from the readings;
  :meth:`effort`: r_e at the bottom (above it, r_e is the level below's report);
* :meth:`judge_below` (not at the bottom): its verdict on the level below's
  transition into this tick, a :class:`~dacs_bus.plugin.Judgement`, and
  whether the level below has performed the command it was given.

The base class does the rest, the same for every level: Eq. 1, the ABM's own
transitions, the trace row, the step costs, the checkpoint and the policy query.
"""
from __future__ import annotations

from typing import Any, ClassVar

from dacs_bus.plugin import Judgement, LevelInputs, LevelOutputs, LevelPlugin

from .abm import ABM, ABMParams
from .costs import RecentCosts, StepCounter


class AdaptiveLevel(LevelPlugin):
    adaptive = True
    Params: ClassVar[type]
    #: columns every adaptive level writes; a plugin adds its own with ``extra_fields``
    base_fields: ClassVar[tuple[str, ...]] = ("command", "state", "action", "judged", "r_e", "r_g", "r_s",
                                              "r_t", "performed")
    extra_fields: ClassVar[tuple[str, ...]] = ()
    #: the commands' names on the progress line (default: their first five letters)
    short_names: ClassVar[tuple[str, ...] | None] = None
    #: :meth:`observe` gives one sensor vector per command (the ABM's ``per_command_states``)
    command_states: ClassVar[bool] = False

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "trace_fields" not in cls.__dict__:
            cls.trace_fields = cls.base_fields + cls.extra_fields

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        abm: ABMParams = self.cfg
        self.abm = ABM(abm, n_commands=len(self.commands), n_actions=self.n_actions(), seed=seed,
                       allowed_fn=self.allowed, mirror_fn=self.mirrors, per_command_states=self.command_states)
        self.weights = abm.weights
        self.steps = StepCounter()
        self.recent = RecentCosts(self.short_names or tuple(c[:5] for c in self.commands))
        self.last_tick: int | None = None
        self._judge_next: tuple | None = None   # (tick, command, r_e, r_s) of the move learn() judges
        self._down: list = []                    # our last two outputs downward: [(tick, action)]

    # ---- what a plugin says ------------------------------------------------
    def n_actions(self) -> int:
        return len(self.actions)

    def observe(self, sense) -> tuple:
        """The level's own sensor vector (ints for the ideal classifier)."""
        raise NotImplementedError

    def pain(self, sense) -> float:
        """r_s of the move into this tick (<= 0)."""
        return 0.0

    def effort(self, sense) -> float:
        """r_e of the move into this tick at the bottom level (<= 0)."""
        return 0.0

    def judge_below(self, inputs: LevelInputs, command: int | None, previous: int | None) -> tuple[Judgement, bool]:
        """The level below's transition into this tick, made under ``previous`` (our
        action in force at t-1; None: no judgement), with ``command`` in force now:
        (the judgement sent down, whether the below has performed ``previous``)."""
        return Judgement(), False

    def allowed(self, state) -> Any:
        """The actions allowed in ``state`` (None: all)."""
        return None

    def mirrors(self, s, u, w, outcomes):
        """Further transitions to learn from, mirror images of this one: (s, u, w, outcomes)."""
        return ()

    def output(self, u: int) -> Any:
        return int(u)

    def telemetry(self, sense) -> dict:
        return {}

    def on_faults(self) -> None:
        """The faults reading changed (the ABM has already readapted if asked)."""

    def classify(self, sense) -> Any:
        """The level's state for these readings (with ``command_states``, one per command)."""
        if self.command_states:
            return tuple(self.abm.classify(x) for x in self.observe(sense))
        return self.abm.classify(self.observe(sense))

    # ---- the lockstep's calls ----------------------------------------------
    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense, t = inputs.sense, inputs.tick
        if self.abm.faults_changed(sense.faults):
            self.on_faults()
        w = self.classify(sense)
        r_s = self.pain(sense)
        r_e = self.effort(sense) if self.bottom else float(inputs.report_below or 0.0)
        command = 0 if inputs.command is None else int(inputs.command)
        continuous = self.last_tick == t - 1 and not sense.reset
        below = Judgement()
        below_done = False
        if not self.bottom:
            prev = next((a for k, a in self._down if k == t - 2), None) if continuous else None
            now = next((a for k, a in self._down if k == t - 1), None)
            below, below_done = self.judge_below(inputs, now, prev)
        self._judge_next = (t, self.abm.open.command, r_e, r_s) if continuous and self.abm.open else None
        u = self.abm.sense(t, command, w, r_e, r_s, continuous=continuous, below_done=below_done)
        self.last_tick = t
        action = self.output(u)
        if not self.bottom:
            self._down = [x for x in self._down if x[0] == t - 1] + [(t, action)]
        v = self.abm.view(w, command)
        row = {"command": command, "state": list(v) if isinstance(v, tuple) else [v], "action": action,
               "judged": -1, "r_e": r_e, "r_g": 0.0, "r_s": r_s, "r_t": 0.0, "performed": False,
               **self.telemetry(sense)}
        return LevelOutputs(action=action, r_g_below=below.r_g, performed_below=below.performed,
                            verdicts_below=below.verdicts, goals_below=below.goals,
                            potentials_below=below.potentials,
                            report=self.weights.a_e * r_e + self.weights.a_s * r_s, telemetry=row)

    def learn(self, judgement: Judgement | None) -> dict:
        pending, self._judge_next = self._judge_next, None
        if pending is None or judgement is None:
            return {"progress": self.recent.line()}
        t, c, r_e, r_s = pending
        r_g, performed = float(judgement.r_g), bool(judgement.performed)
        r_t = self.weights.total(r_e, r_g, r_s)  # Eq. 1, unshaped: the trace's and the step costs'
        self.recent.add(self.steps.feed(t, c, r_t, performed))
        self.abm.judged(r_g, performed, judgement.verdicts, judgement.goals, judgement.potentials)
        return {"judged": c, "r_g": r_g, "r_t": r_t, "performed": performed, "progress": self.recent.line()}

    def state_dict(self) -> dict:
        return {"abm": self.abm.state_dict(), "last_tick": self.last_tick, "steps": self.steps.state_dict(),
                "recent": self.recent.state_dict(), "down": [list(x) for x in self._down]}

    def load_state_dict(self, state: dict) -> None:
        self.abm.load_state_dict(state["abm"])
        self.last_tick = state["last_tick"]
        self.steps.load_state_dict(state["steps"])
        self.recent.load_state_dict(state["recent"])
        self._down = [tuple(x) for x in state.get("down", [])]
        self.on_faults()

    # ---- sharing with the other robots' same level (dacs_bus.stepper) --------
    def share_enable(self) -> None:
        self.abm.share_enable()

    def share_export(self) -> list:
        """What this level learned since the last exchange (msgpack-able)."""
        return self.abm.share_export()

    def share_check(self, segments) -> None:
        """ValueError if a peer's export is malformed."""
        self.abm.share_check(segments)

    def share_merge(self, exports: list, own: int) -> None:
        """Merge one exchange's exports, one per robot in the run's order (``own``: ours)."""
        self.abm.share_merge(exports, own)

    def policy(self, query: dict) -> dict:
        cmds = self.commands if "command" not in query else (self.commands[int(query["command"])],)
        state = None
        if "state" in query:
            state = tuple(int(x) for x in str(query["state"]).split(","))
        table = self.abm.policy(self.commands, state, label=self.output)
        return {"adaptive": True, "commands": list(self.commands), "actions": list(self.actions),
                "policy": {c: table[c] for c in cmds}}

"""The locomotion ABM of the quadruped (paper Sec. III, Eqs. 10-18).

* Commands (Eq. 10): the modes of body motion the gait drive can sense:
  0 forward, 1 backward, 2 left turn, 3 right turn.
* Actions (Eqs. 11-12): one of hold, v_ex, v_rt, h_ex, h_rt per leg;
  ``u = sum_i a_i * 5**i`` (leg0 least significant), 625 in all.
* State (Eq. 18): per leg and direction the quantized foot force (Eq. 13)
  and position (Eq. 14): the 16-vector is the class (idealized
  classification), or an ART2-A category of the raw readings.
  ``state_features = "contact"`` drops the horizontal foot force (12-vector).
* ``prune_equivalent``: evaluate only actions with no redundant leg command
  (81 of 625; see :func:`effective_actions`). With ``prune_faulty`` too, a
  command to an actuator that the world's ``faults`` reading names as failed
  is redundant as well (it does what ``hold`` does): 54 actions with one
  failed actuator.
* Reinforcement (Eq. 1): ``r_t = a_e r_e + a_g r_g + a_s r_s`` with
  r_g from the gait drive (Eq. 15: 0 performed, -R_g not), r_e = -R_low
  for easy operation and -R_high for difficult (Eq. 16: difficult when the
  tick's actuator work exceeds ``difficult_work_j``), r_s = -R_s when the
  belly touches (Eq. 17). Paper values R_g = 1, R_low = 1, R_high = 2, R_s = 4.
* Learning: TD (Eqs. 3-8) on the transition into this tick. With
  ``learn_all_commands`` (default) the drive's verdicts for every mode
  update every command's evaluations from each transition (off-policy, the
  same Eq. 4-8 rule; each command still has its own Q^c); off, only the
  commanded one learns, the paper's plain scheme.
* ``learner_kind``: ``"td"`` the paper's tabular TD (:class:`TDLearner`,
  Eqs. 3-8), ``"hybrid"`` (default) the joint table of Eqs. 3-8 with a
  learned per-leg factored prior for untried actions and a per-pair decaying
  step size (:class:`services.abm.hybrid.HybridLearner`); ``learner`` params
  are the chosen class's parameter dataclass (``TDParams``, ``HybridParams``;
  :func:`services.abm.protocol.make_learner`).
* ``weights`` ``{a_e, a_g, a_s}`` (default 1, 1, 1): Eq. 1's relative importances;
  ``R_g`` (default 1): Eq. 15's r_g of an unperformed mode, for the modes the drive
  judges besides the commanded one.
* ``state_features = "posture"``: only (pos_v, pos_h) per leg (<= 256 states;
  what ``deploy/paper.toml`` uses: with symmetry it learned best, README
  "Learning").
* ``symmetry`` (``"none"`` default, ``"all"``, or some of ``"lr"``, ``"fb"``,
  ``"rot"``): also learn from the mirror images of each transition
  (:mod:`services.levels.symmetry`) while the world reports no failed
  actuator (a crippled body is not symmetric); needs ``learn_all_commands``
  and the ideal classifier.
* ``readapt_on_fault``: when the world's ``faults`` reading changes, restart
  the learner's step-size and exploration schedules
  (:meth:`services.abm.hybrid.HybridLearner.readapt`; the paper's fixed-eta
  ``TDLearner`` restarts its exploration only), keeping its evaluations.
* ``shaping`` (weight, default 0: off): potential-based shaping of every
  mode's r_g by its net progress toward the next step
  (:mod:`services.levels.shaping`; ``shaping_judge``: the drive's thresholds,
  default the drive's defaults). Only the learner sees it: the trace's r_t and
  the step costs stay the paper's.
* ``stall_explore`` (ticks, default 0: off): once the commanded mode has gone
  that many ticks without a performed step (a stall, typically a loop that
  aliased posture states hide), choose the action exploring as in an unvisited
  state (Eq. 3's zeta at n = 0) until the next step. (The judgement of the
  transition into tick t comes after the action of t is out, so the count is
  the one up to t-1.)
* ``mask_faulty`` (default false; posture state only): the position of an actuator
  the world reports failed reads +1 in the state, whatever it is. A free actuator's
  carriage ends each cycle wherever the ground left it (measured, leg0 h free: -3.2
  to +2.1 cm in a scripted trot), so its sign only splits states at random.
* ``frozen`` (default false): act on the learned evaluations and learn nothing:
  the greedy action (Eq. 3 with zeta = 0, no stall exploration, no readapting),
  no update. With ``dacs run --init DIR`` it replays a learned policy, e.g. to
  see how a fixed policy's step costs scatter (docs/learning.md, fifth round). A greedy
  policy may loop where the learning run's stall exploration got out (measured:
  8 of 80 gait-phases over ten seeds).
* Report up: this tick's cost ``a_e r_e + a_s r_s`` (the level above's r_e).
"""
from __future__ import annotations

import itertools

import numpy as np

from dacs_bus.plugin import Judgement, LevelInputs, LevelOutputs, LevelPlugin

from ..abm.actions import decode_action, encode_action
from ..abm.classifier import make_classifier
from ..abm.protocol import Outcome, make_learner
from ..abm.reinforcement import ReinforcementWeights, goal_reinforcement
from .costs import RecentCosts, StepCounter
from .gait_drive import MODES
from .params import merged_params
from .shaping import ProgressShaping
from .symmetry import mirror_action, mirror_mode, mirror_state, mirror_values, mirror_verdicts, parse_mirrors

DEFAULTS = {
    "R_low": 1.0,
    "R_high": 2.0,
    "R_s": 4.0,
    "difficult_work_j": 0.5,
    "learn_all_commands": True,
    "classifier": "ideal",
    "state_features": "paper",
    "prune_equivalent": False,
    "prune_faulty": False,
    "classifier_params": {},
    "learner": {},
    "learner_kind": "hybrid",
    "weights": {},
    "R_g": 1.0,
    "symmetry": "none",
    "readapt_on_fault": False,
    "shaping": 0.0,
    "shaping_judge": {},
    "stall_explore": 0,
    "frozen": False,
    "mask_faulty": False,
}
SHORT = ("fwd", "back", "left", "right")  # MODES on the progress line


STATE_FEATURES = {
    # Eq. 18: per leg (force_v, force_h, pos_v, pos_h)
    "paper": lambda fq, pq, leg: (int(fq[leg][0]), int(fq[leg][1]), int(pq[leg][0]), int(pq[leg][1])),
    # the same without the horizontal foot force, whose sign flickers with the
    # dynamics and multiplies the states visited ~8x (measured: ~2,800 vs ~370)
    "contact": lambda fq, pq, leg: (int(fq[leg][0]), int(pq[leg][0]), int(pq[leg][1])),
    # posture only (pos_v, pos_h per leg): at most 2^8 = 256 states
    "posture": lambda fq, pq, leg: (int(pq[leg][0]), int(pq[leg][1])),
}


def sensor_reinforcement(sense: dict, p: dict) -> tuple[float, float]:
    """(r_e, r_s) of the transition into this tick from its readings (Eqs. 16, 17):
    r_e = -R_high when the actuators' work exceeded ``difficult_work_j``, else -R_low;
    r_s = -R_s when the belly touches."""
    r_e = -p["R_high"] if float(sense["work"]) > p["difficult_work_j"] else -p["R_low"]
    r_s = -p["R_s"] if sense["belly_contact"] else 0.0
    return r_e, r_s


def quantized_state(sense: dict, features: str = "paper") -> tuple[int, ...]:
    """The quantized sensor vector (Eqs. 13-14, 18); each leg's block ends with
    (pos_v, pos_h)."""
    fq, pq = sense["force_q"], sense["pos_q"]
    if len(fq) != 4 or len(pq) != 4:
        raise ValueError("force_q / pos_q: expected 4 legs")
    f = STATE_FEATURES[features]
    return tuple(x for leg in range(4) for x in f(fq, pq, leg))


def effective_actions(state: tuple[int, ...], failed: frozenset = frozenset()) -> np.ndarray:
    """Actions with no redundant leg command: a command that drives an actuator
    to the end it already sits at does what ``hold`` does (an actuator driven
    to an end stays there), so per leg only hold, the vertical move away from
    its end and the horizontal move away from its end remain: 3^4 = 81 of 625.
    ``failed``: (leg, "v" | "h") actuators that do nothing, whose moves go too."""
    block = len(state) // 4
    per_leg = []
    for leg in range(4):
        pv, ph = state[leg * block + block - 2], state[leg * block + block - 1]
        opts = [0]  # hold
        if (leg, "v") not in failed:
            opts.append(2 if pv > 0 else 1)  # v_rt | v_ex
        if (leg, "h") not in failed:
            opts.append(4 if ph > 0 else 3)  # h_rt | h_ex
        per_leg.append(opts)
    return np.array(sorted(encode_action(c) for c in itertools.product(*per_leg)))


def raw_features(sense: dict) -> list[float]:
    """Raw sensor vector for ART2-A: forces (N) and positions (scaled to cm)."""
    v = []
    for leg in range(4):
        v += [float(sense["force"][leg][0]), float(sense["force"][leg][1]),
              100.0 * float(sense["pos"][leg][0]), 100.0 * float(sense["pos"][leg][1])]
    return v


class LocomotionLevel(LevelPlugin):
    commands = MODES
    adaptive = True
    bottom = True
    trace_fields = ("command", "state", "action", "judged", "r_e", "r_g", "r_s", "r_t", "performed", "work")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        p = merged_params("locomotion", params, DEFAULTS, ("R_low", "R_high", "R_s", "R_g", "difficult_work_j"))
        if p["state_features"] not in STATE_FEATURES:
            raise ValueError(f"state_features: expected one of {sorted(STATE_FEATURES)}, got {p['state_features']!r}")
        if p["prune_equivalent"] and p["classifier"] != "ideal":
            raise ValueError("prune_equivalent needs classifier = 'ideal' (it reads positions from the state)")
        if p["prune_faulty"] and not p["prune_equivalent"]:
            raise ValueError("prune_faulty needs prune_equivalent = true")
        self.mirrors = parse_mirrors(p["symmetry"])
        if self.mirrors and (p["classifier"] != "ideal" or not p["learn_all_commands"]):
            raise ValueError("symmetry needs classifier = 'ideal' and learn_all_commands = true")
        k = p["stall_explore"]
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"stall_explore: expected an int >= 0 (ticks; 0 = off), got {k!r}")
        if k and p["learner_kind"] == "td":
            raise ValueError("stall_explore needs learner_kind 'hybrid'")
        if p["mask_faulty"] and p["state_features"] != "posture":
            raise ValueError("mask_faulty needs state_features = 'posture'")
        if not isinstance(p["frozen"], bool):
            raise ValueError(f"frozen: expected true or false, got {p['frozen']!r}")
        self.p = p
        self.faults: list = []  # the last faults reading (readapt_on_fault)
        w8 = p["weights"]
        if not isinstance(w8, dict) or set(w8) - {"a_e", "a_g", "a_s"} or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in w8.values()):
            raise ValueError(f"weights: expected a table of numbers a_e, a_g, a_s, got {w8!r}")
        self.weights = ReinforcementWeights(**{k: float(v) for k, v in w8.items()})  # Eq. 1
        allowed = self._allowed_actions if p["prune_equivalent"] else None
        self.learner = make_learner(p["learner_kind"], p["learner"], n_actions=5 ** 4, seed=seed,
                                    allowed_fn=allowed)
        self.shaping = None
        if p["shaping"]:
            if not p["learn_all_commands"]:
                raise ValueError("shaping needs learn_all_commands = true")
            self.shaping = ProgressShaping(p["shaping"], self.learner.gamma, p["shaping_judge"])
        self.classifier = make_classifier(p["classifier"], **p["classifier_params"])
        self.prev: tuple | None = None  # (tick, state, action, command)
        self._pending: tuple | None = None  # the transition learn() will learn from
        self.steps = StepCounter()
        self.recent = RecentCosts(SHORT)

    def _allowed_actions(self, state: tuple[int, ...]) -> np.ndarray:
        failed = frozenset((int(leg), str(d)) for leg, d in self.faults) if self.p["prune_faulty"] else frozenset()
        return effective_actions(state, failed)

    def classify(self, sense: dict):
        if self.p["classifier"] == "ideal":
            q = quantized_state(sense, self.p["state_features"])
            if self.p["mask_faulty"] and sense.get("faults"):
                # a free actuator's position is wherever the ground left it: not a state
                q = list(q)
                for leg, d in sense["faults"]:
                    q[2 * int(leg) + (0 if d == "v" else 1)] = 1
                q = tuple(q)
            return self.classifier(q)
        return self.classifier(raw_features(sense))

    def reinforcement(self, sense: dict) -> tuple[float, float]:
        """(r_e, r_s) of the transition into this tick (Eqs. 16, 17)."""
        return sensor_reinforcement(sense, self.p)

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        """Classify tick t's readings and choose its action (Eq. 3); the transition
        into t waits for the drive's judgement in :meth:`learn`."""
        sense = inputs.sense
        faults = [list(f) for f in sense.get("faults", [])]
        if faults != self.faults:
            if self.p["readapt_on_fault"] and not self.p["frozen"]:
                self.learner.readapt()
            self.faults = faults
            if self.p["prune_faulty"]:
                self.learner.forget_allowed()
        w = self.classify(sense)
        r_e, r_s = self.reinforcement(sense)
        command = 0 if inputs.command is None else int(inputs.command)
        if not 0 <= command < len(MODES):
            raise ValueError(f"command {command} not in 0..{len(MODES) - 1}")
        self._pending = None
        if self.prev is not None and self.prev[0] == inputs.tick - 1 and not sense.get("reset", False):
            _, s, u, c = self.prev
            self._pending = (inputs.tick, s, u, w, c, r_e, r_s, sense["motion"], bool(sense["belly_contact"]),
                             command != c)
        k = self.p["stall_explore"]
        stalled = bool(k) and self.steps.command == command and self.steps.n >= k
        if self.p["frozen"]:
            u = self.learner.greedy(command, w)
        else:
            u = self.learner.act(command, w, afresh=True) if stalled else self.learner.act(command, w)
        self.prev = (inputs.tick, w, u, command)
        wts = self.weights
        row = {"command": command, "state": list(w) if isinstance(w, tuple) else [w],
               "action": list(decode_action(u)), "judged": -1, "r_e": r_e, "r_g": 0.0, "r_s": r_s,
               "r_t": 0.0, "performed": False, "work": float(sense["work"])}
        return LevelOutputs(action=list(decode_action(u)), report=wts.a_e * r_e + wts.a_s * r_s, telemetry=row)

    def learn(self, judgement: Judgement | None) -> dict:
        """Eqs. 1, 4-8 for the transition into this tick, once its action is out and
        the drive's judgement is in: the update overlaps the world's physics step.
        (So the action of tick t is chosen on the evaluations before the update from
        t-1 -> t: a one-tick delay, the same in one process or many.)"""
        pending, self._pending = self._pending, None
        if pending is None or judgement is None:
            return {"progress": self.progress()}
        tick, s, u, w, c, r_e, r_s, motion, belly, switched = pending
        r_g, performed = float(judgement.r_g), bool(judgement.performed)
        r_t = self.weights.total(r_e, r_g, r_s)  # Eq. 1
        self.recent.add(self.steps.feed(tick, c, r_t, performed))
        verdicts = tuple(bool(v) for v in judgement.verdicts)
        if self.p["frozen"]:  # a replayed policy: costs counted, nothing learned
            pass
        elif self.p["learn_all_commands"] and len(verdicts) == len(MODES):
            shaped = None
            if self.shaping is not None:
                shaped = self.shaping.transition(motion, belly, verdicts, switched=switched, faulty=bool(self.faults))
            self._learn_shared(s, u, w, c, r_e, r_s, verdicts, shaped)
        else:
            self.learner.update(s, u, w, [Outcome(c, r_t, performed)], commanded=c)
        return {"judged": c, "r_g": r_g, "r_t": r_t, "performed": performed, "progress": self.progress()}

    def _learn_shared(self, s, u, w, c: int, r_e: float, r_s: float, verdicts: tuple, shaped) -> None:
        """Every command's evaluations from one transition (learn_all_commands), and
        from its mirror images while the body is intact (symmetry)."""
        R_g = self.p["R_g"]
        r_gs = tuple(goal_reinforcement(v, R_g) for v in verdicts) if shaped is None else \
            tuple(goal_reinforcement(v, R_g) + x for v, x in zip(verdicts, shaped))

        def outcomes(verdicts, r_gs):  # Eq. 1 per mode
            return [Outcome(i, self.weights.total(r_e, r_g, r_s), v) for i, (v, r_g) in enumerate(zip(verdicts, r_gs))]

        self.learner.update(s, u, w, outcomes(verdicts, r_gs), commanded=c)
        for m in () if self.faults else self.mirrors:  # this tick's faults reading (set in step)
            f = self.p["state_features"]
            self.learner.update(mirror_state(s, m, f), mirror_action(u, m), mirror_state(w, m, f),
                                outcomes(mirror_verdicts(verdicts, m), mirror_values(r_gs, m)),
                                commanded=mirror_mode(c, m))

    def progress(self) -> str:
        return self.recent.line()

    def state_dict(self) -> dict:
        prev = None
        if self.prev is not None:
            t, s, u, c = self.prev
            prev = [t, list(s) if isinstance(s, tuple) else s, u, c]
        return {"learner": self.learner.state_dict(), "classifier": self.classifier.state_dict(),
                "prev": prev, "steps": self.steps.state_dict(), "recent": self.recent.state_dict(),
                "faults": self.faults, "shaping": None if self.shaping is None else self.shaping.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_state_dict(state["learner"])
        self.classifier.load_state_dict(state["classifier"])
        prev = state["prev"]
        if prev is not None:
            t, s, u, c = prev
            prev = (t, tuple(s) if isinstance(s, list) else s, u, c)
        self.prev = prev
        self.steps.load_state_dict(state["steps"])
        self.recent.load_state_dict(state["recent"])
        self.faults = [list(f) for f in state.get("faults", [])]
        self.learner.forget_allowed()  # prune_faulty reads the restored faults
        if self.shaping is not None and state.get("shaping") is not None:
            self.shaping.load_state_dict(state["shaping"])

    def policy(self, query: dict) -> dict:
        """Evaluations and greedy actions: one state (``state=i,j,...``) or all visited."""
        commands = [int(query["command"])] if "command" in query else list(range(len(MODES)))
        out = {"adaptive": True, "commands": list(MODES), "policy": {}}
        for c in commands:
            if "state" in query:
                s = tuple(int(x) for x in str(query["state"]).split(","))
                states = [s]
            else:
                states = self.learner.visited_states(c)
            rows = []
            for s in states:
                q = self.learner.evaluations(c, s)
                g = self.learner.greedy(c, s)
                rows.append({"state": list(s) if isinstance(s, tuple) else s, "greedy": list(decode_action(g)),
                             "value": float(q[g]), "visits": self.learner.visits(c, s),
                             **({"q": [float(x) for x in q]} if "state" in query else {})})
            out["policy"][MODES[c]] = rows
        return out



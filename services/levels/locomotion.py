"""The locomotion ABM of the quadruped (paper Sec. III, Eqs. 10-18), on :class:`AdaptiveLevel`.

* Commands (Eq. 10): the modes of body motion its judge can sense:
  0 forward, 1 backward, 2 left turn, 3 right turn.
* Actions (Eqs. 11-12): one of hold, v_ex, v_rt, h_ex, h_rt per leg;
  ``u = sum_i a_i * 5**i`` (leg0 least significant), 625 in all.
* State (Eq. 18): per leg the quantized foot force (Eq. 13) and actuator
  position (Eq. 14), ``state_features``: ``"paper"`` (force_v, force_h,
  pos_v, pos_h), ``"contact"`` (without force_h, whose sign flickers with the
  dynamics and multiplies the states visited ~8x), ``"posture"`` (pos_v,
  pos_h: at most 256 states); or an ART2-A category of the raw readings.
* Reinforcement (Eq. 1): r_g from the judge above (Eq. 15); r_e = -R_low for
  easy operation and -R_high for difficult (Eq. 16: difficult when the tick's
  actuator work exceeds ``difficult_work_j``); r_s = -R_s when the belly
  touches (Eq. 17). Paper values R_g = 1, R_low = 1, R_high = 2, R_s = 4.
* Its own transitions last one tick (``max_ticks = 1``): the paper's rule.
* ``prune_equivalent``: evaluate only actions with no redundant leg command
  (81 of 625, :func:`effective_actions`); with ``prune_faulty`` a command to an
  actuator the ``faults`` reading names as failed is redundant too (54 with one).
* ``mask_faulty`` (posture state): a failed actuator's position reads +1
  whatever it is: a free carriage ends each cycle wherever the ground left it
  (measured, leg0 h free: -3.2 to +2.1 cm in a scripted trot), so its sign only
  splits states at random.
* ``symmetry`` (``"none"``, ``"all"``, or some of ``"lr"``, ``"fb"``, ``"rot"``):
  also learn from the mirror images of each transition
  (:mod:`services.levels.symmetry`) while the body is intact.
* Report up: this tick's ``a_e r_e + a_s r_s`` (the level above's r_e).
"""
from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from dacs_bus.params import param

from ..abm.abm import ABMParams
from ..abm.actions import decode_action, encode_action
from ..abm.level import AdaptiveLevel
from ..abm.protocol import Outcome
from .progress import MODES
from .symmetry import mirror_action, mirror_mode, mirror_state, mirror_values, parse_mirrors


@dataclass(frozen=True)
class BodyCosts:
    """The body's own reinforcements (Eqs. 16, 17), for any bottom level of the quadruped."""
    R_low: float = param(1.0, "Eq. 16: -r_e of an easy tick", ge=0)
    R_high: float = param(2.0, "Eq. 16: -r_e of a difficult tick", ge=0)
    R_s: float = param(4.0, "Eq. 17: -r_s while the belly touches", ge=0)
    difficult_work_j: float = param(0.35, "Eq. 16: a tick is difficult above this actuator work, J (0.35: "
                                          "the trot's swing costs R_high, its stance R_low; docs/locomotion.md)", ge=0)

    def effort(self, sense) -> float:
        """r_e (Eq. 16): -R_high when the tick's actuator work exceeded difficult_work_j, else -R_low."""
        return -self.R_high if float(sense.work) > self.difficult_work_j else -self.R_low

    def pain(self, sense) -> float:
        """r_s (Eq. 17): -R_s while the belly touches."""
        return -self.R_s if sense.belly_contact else 0.0


@dataclass(frozen=True)
class LocomotionParams(BodyCosts, ABMParams):
    learner_kind: Literal["hybrid", "td"] = param("hybrid", "'hybrid': the joint table with a learned per-leg "
                                                            "prior for untried actions; 'td': the paper's rule")
    learner: Mapping | Any = param(
        {"gamma": 0.95, "eta": 0.5, "eta_power": 1.0, "eta_min": 0.1, "stick": 0.5, "q_init": -8.0,
         "exploration": {"z0": 5.0, "n0": 100.0}},
        "the learner's parameters (learner.* below); a table changes the keys it names, in its tables too")
    state_features: Literal["paper", "contact", "posture"] = param("posture", "the per-leg readings in the state")
    prune_equivalent: bool = param(True, "evaluate only actions without redundant leg commands")
    prune_faulty: bool = param(True, "a command to a failed actuator counts as redundant")
    mask_faulty: bool = param(True, "a failed actuator's position is not part of the state")
    symmetry: str | tuple[str, ...] = param("all", "learn from mirror images while intact: none, all, "
                                                   "or a list of lr, fb, rot")
    shaping: float = param(1.0, "weight of the judge's shaping potentials (0: off)", ge=0)
    readapt_on_fault: bool = param(True, "when the faults reading changes, restart the learner's step-size and "
                                         "exploration schedules, keeping its evaluations")

    def __post_init__(self) -> None:
        super().__post_init__()
        parse_mirrors(self.symmetry)  # raises on a bad name
        ideal = self.classifier == "ideal"
        if self.prune_equivalent and not ideal:
            raise ValueError("prune_equivalent: needs classifier = 'ideal' (it reads positions from the state)")
        if self.prune_faulty and not self.prune_equivalent:
            raise ValueError("prune_faulty: needs prune_equivalent = true")
        if parse_mirrors(self.symmetry) and (not ideal or not self.learn_all_commands):
            raise ValueError("symmetry: needs classifier = 'ideal' and learn_all_commands = true")
        if self.shaping and not self.learn_all_commands:
            raise ValueError("shaping: needs learn_all_commands = true (the judge's potentials come per command)")
        if self.mask_faulty and self.state_features != "posture":
            raise ValueError("mask_faulty: needs state_features = 'posture'")


SHORT = ("fwd", "back", "left", "right")  # the modes on the progress line

STATE_FEATURES = {
    "paper": lambda fq, pq, leg: (int(fq[leg][0]), int(fq[leg][1]), int(pq[leg][0]), int(pq[leg][1])),
    "contact": lambda fq, pq, leg: (int(fq[leg][0]), int(pq[leg][0]), int(pq[leg][1])),
    "posture": lambda fq, pq, leg: (int(pq[leg][0]), int(pq[leg][1])),
}


def quantized_state(sense, features: str = "paper") -> tuple[int, ...]:
    """The quantized sensor vector (Eqs. 13-14, 18); each leg's block ends with (pos_v, pos_h)."""
    f = STATE_FEATURES[features]
    return tuple(x for leg in range(4) for x in f(sense.force_q, sense.pos_q, leg))


def effective_actions(state: tuple[int, ...], failed: frozenset = frozenset()) -> np.ndarray:
    """Actions with no redundant leg command: a command that drives an actuator
    to the end it already sits at does what ``hold`` does, so per leg only hold,
    the vertical move away from its end and the horizontal move away from its end
    remain: 3^4 = 81 of 625. ``failed``: (leg, "v" | "h") actuators that do nothing."""
    return np.array(sorted(encode_action(c) for c in itertools.product(*_leg_options(state, failed))))


def pruned_equivalent(frame, state: tuple[int, ...], failed: frozenset = frozenset()) -> tuple[int, ...]:
    """``frame`` (one command per leg) with each redundant leg command a hold: the action
    of :func:`effective_actions` that does what ``frame`` does in ``state``."""
    return tuple(a if a in opts else 0 for a, opts in zip(frame, _leg_options(state, failed)))


def _leg_options(state: tuple[int, ...], failed: frozenset) -> list[list[int]]:
    """Per leg, its commands that are not redundant in ``state`` (hold first)."""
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
    return per_leg


def raw_features(sense) -> list[float]:
    """Raw sensor vector for ART2-A: forces (N) and positions (cm)."""
    v = []
    for leg in range(4):
        v += [float(sense.force[leg][0]), float(sense.force[leg][1]),
              100.0 * float(sense.pos[leg][0]), 100.0 * float(sense.pos[leg][1])]
    return v


class LocomotionLevel(AdaptiveLevel):
    commands = MODES
    bottom = True
    Params = LocomotionParams
    short_names = SHORT
    extra_fields = ("work",)

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.mirror_names = parse_mirrors(self.cfg.symmetry)

    def n_actions(self) -> int:
        return 5 ** 4

    def observe(self, sense) -> tuple:
        if self.cfg.classifier != "ideal":
            return tuple(raw_features(sense))
        q = quantized_state(sense, self.cfg.state_features)
        if self.cfg.mask_faulty and sense.faults:
            q = list(q)
            for leg, d in sense.faults:
                q[2 * int(leg) + (0 if d == "v" else 1)] = 1
            q = tuple(q)
        return q

    def effort(self, sense) -> float:
        return self.cfg.effort(sense)

    def pain(self, sense) -> float:
        return self.cfg.pain(sense)

    def allowed(self, state):
        if not self.cfg.prune_equivalent:
            return None
        failed = frozenset((int(leg), str(d)) for leg, d in self.abm.faults) if self.cfg.prune_faulty else frozenset()
        return effective_actions(state, failed)

    def mirrors(self, s, u, w, outcomes):
        if self.abm.faults:  # a crippled body is not symmetric
            return
        f = self.cfg.state_features
        r_t = tuple(o.r_t for o in outcomes)
        done = tuple(o.performed for o in outcomes)
        for m in self.mirror_names:
            rm, dm = mirror_values(r_t, m), mirror_values(done, m)
            yield (mirror_state(s, m, f), mirror_action(u, m), mirror_state(w, m, f),
                   tuple(Outcome(c, rm[c], bool(dm[c])) for c in range(len(MODES))))

    def output(self, u: int) -> list[int]:
        return list(decode_action(u))

    def telemetry(self, sense) -> dict:
        return {"work": float(sense.work)}

"""The net-progress judge of the locomotion modes (paper Eq. 15), a reusable part.

Any level that commands the locomotion ABM judges it with this: the gait
drive (``gait``) and the navigation ABM (``navigation``). Per mode it sums the
body's motion (``motion.forward``, ``motion.yaw``, body frame) since that
mode's last performed step, or since progress was last restarted, and a
transition performs a step of

* forward:  when ``sum dx >= forward_min_m`` and ``|sum dyaw| <= yaw_tol_rad``
* backward: when ``sum dx <= -forward_min_m`` and ``|sum dyaw| <= yaw_tol_rad``
* left:     when ``sum dyaw >= yaw_min_rad`` (counter-clockwise) and ``|sum dx| <= 3 cm``
* right:    when ``sum dyaw <= -yaw_min_rad`` and ``|sum dx| <= 3 cm``

then that mode's sums restart. Going the wrong way leaves a debt, so rocking
back and forth earns nothing (judging single transitions instead was fooled
by a learner that rocked the body 4 cm forward and back: a "step" every other
tick with no progress, measured). Drifting across beyond the tolerance starts
the count afresh: a step is made on course. A transition with the belly on the
ground never counts. While the body has a failed actuator the ``faulty``
thresholds replace these (a lame body may veer more).

The judge owns its shaping potential too (Ng, Harada & Russell 1999): per mode
``Phi = sum along / minimum`` clipped to [-2, 1], 0 right after a performed
step. It sends ``(Phi before, Phi after)`` of each transition with its
verdicts, and the judged level adds ``weight * (gamma * after - before)`` to
its r_g if it wants shaping: the thresholds exist once, here.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from dacs_bus.params import param
from dacs_bus.plugin import Judgement

from ..abm.reinforcement import goal_reinforcement

MODES = ("forward", "backward", "left", "right")
TURN_DX_TOL_M = 0.03  # how far a turn step may translate, m (the same for a lame body)


@dataclass(frozen=True)
class Thresholds:
    """What makes a step of each mode."""
    forward_min_m: float = param(0.02, "net forward (backward) motion that makes a straight step, m", ge=0)
    yaw_tol_rad: float = param(0.1, "how far a straight step may veer, rad (a trot veers up to ~2 deg a cycle; "
                               "0.05 lost many real steps, measured)", ge=0)
    yaw_min_rad: float = param(0.05, "net yaw that makes a turn step, rad", ge=0)


@dataclass(frozen=True)
class FaultyThresholds:
    """Thresholds that replace :class:`Thresholds`' while an actuator has failed
    (unset: the same)."""
    forward_min_m: float | None = param(None, "as forward_min_m, for a lame body", ge=0)
    yaw_tol_rad: float | None = param(None, "as yaw_tol_rad, for a lame body", ge=0)
    yaw_min_rad: float | None = param(None, "as yaw_min_rad, for a lame body", ge=0)

    def over(self, base: Thresholds) -> Thresholds:
        return replace(base, **{k: v for k, v in vars(self).items() if v is not None})


@dataclass
class NetProgressJudge:
    """Per-mode net progress (along, across) since the mode's last step."""
    thresholds: Thresholds = field(default_factory=Thresholds)
    faulty: FaultyThresholds = field(default_factory=FaultyThresholds)
    acc: list = field(default_factory=lambda: [[0.0, 0.0] for _ in MODES])

    def __post_init__(self) -> None:
        self._lame = self.faulty.over(self.thresholds)

    def restart(self) -> None:
        """Progress counts afresh (a new mode came into force)."""
        self.acc = [[0.0, 0.0] for _ in MODES]

    def current(self, faulty: bool) -> Thresholds:
        return self._lame if faulty else self.thresholds

    def step_minimum(self, mode: int, faulty: bool = False) -> float:
        t = self.current(faulty)
        return t.forward_min_m if mode < 2 else t.yaw_min_rad

    def potentials(self, faulty: bool = False) -> list[float]:
        """Phi per mode: the progress toward its next step, in steps, clipped to [-2, 1]."""
        return [min(max(along / self.step_minimum(m, faulty), -2.0), 1.0) for m, (along, _) in enumerate(self.acc)]

    def judge(self, dx: float, dyaw: float, belly: bool, faulty: bool = False) -> tuple[bool, ...]:
        """Add one transition's motion (m forward, rad counter-clockwise) to every
        mode's progress; the verdict per mode."""
        th = self.current(faulty)
        verdicts = []
        for m, a in enumerate(self.acc):
            straight = m < 2
            sign = -1.0 if m in (1, 3) else 1.0
            along, across = (dx, dyaw) if straight else (dyaw, dx)
            minimum = self.step_minimum(m, faulty)
            tol = th.yaw_tol_rad if straight else TURN_DX_TOL_M
            a[0] += sign * along
            a[1] += across
            if abs(a[1]) > tol:
                a[0], a[1] = min(a[0], 0.0), 0.0
            ok = not belly and a[0] >= minimum and abs(a[1]) <= tol
            if ok:
                a[0], a[1] = 0.0, 0.0
            verdicts.append(ok)
        return tuple(verdicts)

    def state_dict(self) -> dict:
        return {"acc": [list(a) for a in self.acc]}

    def load_state_dict(self, state: dict) -> None:
        self.acc = [[float(x) for x in a] for a in state["acc"]]


@dataclass(frozen=True)
class JudgeParams:
    """The settings of a level that judges locomotion by net progress (Eq. 15): the gait
    drive, the navigation ABM and the hand-written navigators extend these."""
    R_g: float = param(1.0, "Eq. 15: r_g = -R_g for a transition that performed no step of the mode", ge=0)
    step: Thresholds = param(Thresholds(), "what makes a step of each mode")
    faulty: FaultyThresholds = param(FaultyThresholds(yaw_tol_rad=0.2), "the step thresholds while an actuator "
                                     "has failed (a lame body veers more; 0.2 rad measured, docs/history.md)")

    def locomotion_judge(self) -> "LocomotionJudge":
        """A fresh judge with these settings."""
        return LocomotionJudge(self.R_g, NetProgressJudge(self.step, self.faulty))


@dataclass
class LocomotionJudge:
    """A level above locomotion judges it with this: each tick, the verdict on the
    transition into it (Eq. 15, with verdicts, r_g and shaping potentials for every
    mode), and progress restarted when a new mode comes into force."""
    R_g: float = 1.0
    judge: NetProgressJudge = field(default_factory=NetProgressJudge)

    def __call__(self, sense, judged: int | None, now: int | None) -> Judgement:
        """``judged``: the mode in force over the move into this tick (None: no move to
        judge: the first tick, a restart or a reset); ``now``: the mode in force from now."""
        out = Judgement()
        if judged is not None:
            faulty = bool(sense.faults)
            before = self.judge.potentials(faulty)
            verdicts = self.judge.judge(sense.motion.forward, sense.motion.yaw, bool(sense.belly_contact), faulty)
            after = self.judge.potentials(faulty)
            goals = tuple(goal_reinforcement(v, self.R_g) for v in verdicts)
            out = Judgement(r_g=goals[judged], performed=verdicts[judged], verdicts=verdicts, goals=goals,
                            potentials=tuple((b, 0.0 if v else a) for b, a, v in zip(before, after, verdicts)))
        if now is not None and now != judged:
            self.judge.restart()
        return out

    def state_dict(self) -> dict:
        return self.judge.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.judge.load_state_dict(state)

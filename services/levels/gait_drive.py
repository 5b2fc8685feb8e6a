"""The gait drive: the non-adaptive level above locomotion (paper Sec. III-IV).

It is the robot's drive to move: it commands locomotion modes in turn on a
fixed schedule, so the locomotion ABM learns every gait *and* the transitions
between them, and it judges from the body's motion (its own sensors) whether
the last transition performed the command it gave. It judges *net progress*:
per mode it sums the body's motion (``dx`` forward, ``dyaw``, in the body
frame, from the world's ``motion`` reading) since that mode's last performed
step, or since the last gait switch (see :meth:`GaitDriveLevel.judge_transition`
for debts and drift), and the transition performs a step of

* forward:  when ``sum dx >= forward_min_m`` and ``|sum dyaw| <= yaw_tol_rad``
* backward: when ``sum dx <= -forward_min_m`` and ``|sum dyaw| <= yaw_tol_rad``
* left:     when ``sum dyaw >= yaw_min_rad`` (counter-clockwise) and ``|sum dx| <= turn_dx_tol_m``
* right:    when ``sum dyaw <= -yaw_min_rad`` and ``|sum dx| <= turn_dx_tol_m``

then that mode's sums restart. While the world's ``faults`` reading names a
failed actuator, the ``faulty`` table's thresholds replace these (a lame body
may veer more: ``deploy/paper.toml``). A transition with the belly on the ground
never counts. Judging single transitions instead is easy to fool: a
learner found that pushing all four legs back and then forward again, feet
on the ground, rocks the body 4 cm forward and back, a "step" every other
tick with no progress at all (measured). r_g = 0 if performed, else -R_g
(Eq. 15). It also gives its verdict
for every mode (``verdicts_below``), so the level below may learn all its
evaluation functions from each transition.

Schedule: mode ``order[(tick // period_ticks) % len(order)]`` is in force at
``tick``, a pure function of the tick (a restarted drive resumes the schedule
exactly); as every level does (``dacs_bus.plugin``), the drive sends it out
one tick ahead, at ``tick - 1``. Progress counts afresh at the tick a new
mode comes into force.
"""
from __future__ import annotations

from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin

from .params import merged_params

MODES = ("forward", "backward", "left", "right")

DEFAULTS = {
    "order": list(MODES),
    "period_ticks": 200,
    "R_g": 1.0,
    "forward_min_m": 0.02,
    "yaw_tol_rad": 0.1,  # a trot veers up to ~2 deg a cycle; 0.05 lost many real steps (measured)
    "yaw_min_rad": 0.05,
    "turn_dx_tol_m": 0.03,
    # how far (in step minimums) going the wrong way may put a mode in debt; None: no floor.
    # A floor of 2 let swings wider than 3 minimums earn steps with no net progress (measured,
    # docs/learning.md); with no floor, 5 seeds made more net progress in 5 of 8 gait-phases, and
    # 2-4x more in the crippled turns
    "debt_steps": None,
    # keep the progress beyond the minimum after a step (up to just under one minimum): a step is
    # then a unit of net progress (see judge_transition). Off: over seeds 1-10 it did not make more
    # gaits converge, and the crippled right turn was slower (docs/learning.md)
    "carry": False,
    # thresholds that replace the ones above while the world's ``faults`` reading names a failed
    # actuator (the drive expects less of a lame body), e.g. {yaw_tol_rad = 0.2}; empty: the same
    "faulty": {},
}
THRESHOLDS = ("forward_min_m", "yaw_tol_rad", "yaw_min_rad", "turn_dx_tol_m")


class GaitDriveLevel(LevelPlugin):
    commands = ()
    actions = MODES
    adaptive = False
    trace_fields = ("command", "judged", "performed", "r_g", "dx", "dyaw", "report_below")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        p = merged_params("gait drive", params, DEFAULTS,
                          ("R_g", "forward_min_m", "yaw_tol_rad", "yaw_min_rad", "turn_dx_tol_m"))
        d = p["debt_steps"]
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float)) or d < 0):
            raise ValueError(f"debt_steps: expected a number >= 0 or none, got {d!r}")
        if not isinstance(p["carry"], bool):
            raise ValueError(f"carry: expected true or false, got {p['carry']!r}")
        if not p["order"] or any(m not in MODES for m in p["order"]):
            raise ValueError(f"order: expected a non-empty list of {MODES}, got {p['order']!r}")
        if not isinstance(p["period_ticks"], int) or p["period_ticks"] < 1:
            raise ValueError(f"period_ticks: expected an int >= 1, got {p['period_ticks']!r}")
        f = p["faulty"]
        if not isinstance(f, dict) or set(f) - set(THRESHOLDS):
            raise ValueError(f"faulty: expected a table of some of {list(THRESHOLDS)}, got {f!r}")
        for k, v in f.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
                raise ValueError(f"faulty.{k}: expected a number >= 0, got {v!r}")
        self.p = p
        self.p_faulty = {**p, **f}
        self.order = [MODES.index(m) for m in p["order"]]
        self.last: tuple[int, int] | None = None  # (tick, command) of the last command given
        self.acc = [[0.0, 0.0] for _ in MODES]  # per mode: (sum dx, sum dyaw) since its last step

    def reset_progress(self) -> None:
        self.acc = [[0.0, 0.0] for _ in MODES]

    def thresholds(self, faulty: bool = False) -> dict:
        """The step thresholds in force: ``faulty``'s while an actuator has failed."""
        return self.p_faulty if faulty else self.p

    def step_minimum(self, mode: int, faulty: bool = False) -> float:
        """The net progress along that makes a step of ``mode`` (m or rad)."""
        t = self.thresholds(faulty)
        return t["forward_min_m"] if MODES[mode] in ("forward", "backward") else t["yaw_min_rad"]

    def judge_transition(self, motion, belly: bool, faulty: bool = False) -> tuple[bool, ...]:
        """Add one transition's motion to every mode's progress; the verdict per mode.

        A mode's progress is (along, across): forward/backward count ``dx``
        along and ``dyaw`` across; turns count ``dyaw`` along and ``dx``
        across. Going the wrong way leaves a debt: rocking back and forth earns
        nothing. (``debt_steps``, default none, bounds the debt at that many
        minimums, so that one slip costs less; but then rocking with swings wider
        than ``(debt_steps + 1) * minimum`` earns steps.) Drifting across beyond
        the tolerance starts the count afresh (a step must be made on course).

        With ``carry``, a step keeps the progress beyond the minimum (at most
        just under one minimum, so one tick makes at most two steps' worth) for
        the next step, and restarts only the drift. Without it the excess is
        lost, and steps fall where the sum happens to cross the minimum: a
        6-tick trot netting about 1.0 minimum per half cycle, repeated exactly,
        made steps costing 5 and 11 in an irregular mix (measured, seed 1).
        ``faulty``: judge with the ``faulty`` thresholds.
        """
        dx, dyaw = float(motion[0]), float(motion[2])
        p, th = self.p, self.thresholds(faulty)
        verdicts = []
        for m, a in enumerate(self.acc):
            sign = -1.0 if MODES[m] in ("backward", "right") else 1.0
            straight = MODES[m] in ("forward", "backward")
            along, across = (dx, dyaw) if straight else (dyaw, dx)
            minimum = self.step_minimum(m, faulty)
            tol = th["yaw_tol_rad"] if straight else th["turn_dx_tol_m"]
            a[0] += sign * along
            if p["debt_steps"] is not None:
                a[0] = max(a[0], -p["debt_steps"] * minimum)
            a[1] += across
            if abs(a[1]) > tol:
                a[0], a[1] = min(a[0], 0.0), 0.0
            ok = not belly and a[0] >= minimum and abs(a[1]) <= tol
            if ok:
                a[0], a[1] = (min(a[0] - minimum, 0.999 * minimum) if p["carry"] else 0.0), 0.0
            verdicts.append(ok)
        return tuple(verdicts)

    def scheduled(self, tick: int) -> int:
        return self.order[(tick // self.p["period_ticks"]) % len(self.order)]

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        motion, belly = inputs.sense["motion"], bool(inputs.sense["belly_contact"])
        judged = -1
        performed, r_g = False, 0.0
        verdicts: tuple = ()
        if self.last is not None and self.last[0] == inputs.tick - 1 and not inputs.sense.get("reset", False):
            verdicts = self.judge_transition(motion, belly, faulty=bool(inputs.sense.get("faults")))
            judged = self.last[1]
            performed = verdicts[judged]
            r_g = 0.0 if performed else -float(self.p["R_g"])  # Eq. 15
        command = self.scheduled(inputs.tick)  # in force now
        if self.last is None or command != self.last[1]:
            self.reset_progress()  # a gait switch: progress counts afresh
        self.last = (inputs.tick, command)
        rb = inputs.report_below
        row = {"command": command, "judged": judged, "performed": performed, "r_g": r_g,
               "dx": float(motion[0]), "dyaw": float(motion[2]), "report_below": "" if rb is None else rb}
        return LevelOutputs(action=self.scheduled(inputs.tick + 1), r_g_below=r_g, performed_below=performed,
                            verdicts_below=verdicts, report=0.0, telemetry=row)

    def state_dict(self) -> dict:
        return {"last": list(self.last) if self.last else None, "acc": [list(a) for a in self.acc]}

    def load_state_dict(self, state: dict) -> None:
        self.last = tuple(state["last"]) if state.get("last") else None
        self.acc = [list(a) for a in state["acc"]]

    def policy(self, query: dict) -> dict:
        return {"adaptive": False, "modes": list(MODES), "order": self.p["order"],
                "period_ticks": self.p["period_ticks"], "thresholds": {k: self.p[k] for k in DEFAULTS
                                                                       if k not in ("order", "period_ticks")}}

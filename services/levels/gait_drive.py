"""The gait drive: the non-adaptive level above locomotion (paper Sec. III-IV).

It is the robot's drive to move: it commands the locomotion modes in turn on a
fixed schedule, so that the locomotion ABM learns every gait *and* the
transitions between them, and it judges from the body's net motion (its own
sensors) whether each transition performed a step of the command it gave
(:class:`~services.levels.progress.LocomotionJudge`: verdicts, r_g and shaping
potentials for every mode; Eq. 15).

Schedule: mode ``order[(tick // period_ticks) % len(order)]`` is in force at
``tick``, a pure function of the tick (a restarted drive resumes the schedule
exactly); as every level does (``dacs_bus.plugin``), the drive sends it out
one tick ahead, at ``tick - 1``. Progress counts afresh at the tick a new
mode comes into force.
"""
from __future__ import annotations

from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin

from .progress import MODES, JudgeParams


@dataclass(frozen=True)
class GaitDriveParams(JudgeParams):
    order: tuple[str, ...] = param(MODES, "the modes in turn", choices=MODES)
    period_ticks: int = param(200, "ticks each mode is in force", ge=1)

    def __post_init__(self) -> None:
        if not self.order:
            raise ValueError(f"order: expected a non-empty list of {list(MODES)}")


class GaitDriveLevel(LevelPlugin):
    Params = GaitDriveParams
    commands = ()
    actions = MODES
    adaptive = False
    trace_fields = ("command", "judged", "performed", "r_g", "dx", "dyaw", "report_below")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.order = [MODES.index(m) for m in self.cfg.order]
        self.judge = self.cfg.locomotion_judge()
        self.last: tuple[int, int] | None = None  # (tick, mode in force then)

    def scheduled(self, tick: int) -> int:
        return self.order[(tick // self.cfg.period_ticks) % len(self.order)]

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense, t = inputs.sense, inputs.tick
        continuous = self.last is not None and self.last[0] == t - 1 and not sense.reset
        judged = self.last[1] if continuous else None
        command = self.scheduled(t)  # in force now
        j = self.judge(sense, judged, command)
        self.last = (t, command)
        rb = inputs.report_below
        row = {"command": command, "judged": -1 if judged is None else judged, "performed": j.performed,
               "r_g": j.r_g, "dx": sense.motion.forward, "dyaw": sense.motion.yaw,
               "report_below": "" if rb is None else rb}
        return LevelOutputs(action=self.scheduled(t + 1), r_g_below=j.r_g, performed_below=j.performed,
                            verdicts_below=j.verdicts, goals_below=j.goals, potentials_below=j.potentials,
                            report=0.0, telemetry=row)

    def state_dict(self) -> dict:
        return {"last": list(self.last) if self.last else None, "judge": self.judge.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.last = tuple(state["last"]) if state.get("last") else None
        self.judge.load_state_dict(state["judge"])

    def policy(self, query: dict) -> dict:
        from dacs_bus.params import to_plain
        return {"adaptive": False, "actions": list(MODES), **to_plain(self.cfg)}

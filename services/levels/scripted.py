"""Non-learning levels for tests, benchmarks and demos.

* :class:`ScriptedController` (bottom): plays a cyclic script of actuator
  actions, one per tick (params ``script``: list of 4-int actions; default a
  trot-like forward cycle), ignoring any command. It takes the gait drive's
  commands (``MODES``), so it can stand in for the locomotion level.
* :class:`FixedCommander` (top): commands one fixed command of ``MODES``
  forever (params ``command``, its index, default 0 = forward) and reports
  its below's cost.
"""
from __future__ import annotations

from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin

from .gait_drive import MODES

# hold=0 v_ex=1 v_rt=2 h_ex=3 h_rt=4; legs: 0 FR, 1 FL, 2 RL, 3 RR
DEFAULT_SCRIPT = [
    [2, 0, 2, 0],  # lift the FR/RL diagonal
    [3, 4, 3, 4],  # swing it forward, push the other diagonal back
    [1, 0, 1, 0],  # put it down
    [0, 2, 0, 2],  # lift the FL/RR diagonal
    [4, 3, 4, 3],  # swing it forward, push the first back
    [0, 1, 0, 1],  # put it down
]


def check_script(script, name: str = "script") -> list[list[int]]:
    if not isinstance(script, (list, tuple)) or not script:
        raise ValueError(f"{name}: expected a non-empty list of 4-int actions")
    for i, a in enumerate(script):
        if not (isinstance(a, (list, tuple)) and len(a) == 4 and all(isinstance(x, int) and 0 <= x <= 4 for x in a)):
            raise ValueError(f"{name}[{i}]: expected 4 ints in 0..4, got {a!r}")
    return [list(a) for a in script]


@dataclass(frozen=True)
class ScriptedParams:
    script: tuple = param(DEFAULT_SCRIPT, "the cycle of actions, 4 leg commands each (0 hold, 1 v_ex, 2 v_rt, "
                                         "3 h_ex, 4 h_rt)")

    def __post_init__(self) -> None:
        check_script(self.script)


@dataclass(frozen=True)
class FixedCommandParams:
    command: int = param(0, "the command it always gives, an index into forward, backward, left, right",
                         ge=0, le=len(MODES) - 1)


class ScriptedController(LevelPlugin):
    Params = ScriptedParams
    commands = MODES  # accepted, and ignored
    bottom = True
    trace_fields = ("command", "action", "forward", "yaw", "belly")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.script = check_script(self.cfg.script)
        self.n = 0

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense = inputs.sense
        forward, yaw = float(sense.motion.forward), float(sense.motion.yaw)
        belly = bool(sense.belly_contact)
        action = self.script[self.n % len(self.script)]
        self.n += 1
        row = {"command": inputs.command if inputs.command is not None else -1, "action": action,
               "forward": forward, "yaw": yaw, "belly": belly}
        return LevelOutputs(action=action, report=-1.0, telemetry=row)

    def state_dict(self) -> dict:
        return {"n": self.n}

    def load_state_dict(self, state: dict) -> None:
        self.n = int(state["n"])


class FixedCommander(LevelPlugin):
    Params = FixedCommandParams
    commands = ()
    actions = MODES
    trace_fields = ("command", "report_below")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.command = self.cfg.command

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        rb = inputs.report_below
        return LevelOutputs(action=self.command, r_g_below=0.0, performed_below=True,
                            report=0.0 if rb is None else rb,
                            telemetry={"command": self.command, "report_below": "" if rb is None else rb})

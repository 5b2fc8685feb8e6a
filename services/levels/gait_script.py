"""A fixed bottom level that walks hand-written gaits: the baseline for the locomotion ABM.

It takes the locomotion level's place under the gait drive: the same commands
(forward, backward, left, right), the same reinforcements (r_e from the
actuators' work, Eq. 16; r_s from the belly, Eq. 17; r_g from the drive's
judgement, Eq. 15; r_t = r_e + r_g + r_s, Eq. 1 with unit weights) and the
same trace fields, so ``dacs up`` / ``dacs run`` write the same steps.csv,
summary.json and figures for it as for a learned policy. It learns nothing:
per command it plays that command's cycle of frames (``gaits``, one 4-int
action per frame, a leg's index into hold, v_ex, v_rt, h_ex, h_rt), from
frame 0 whenever the command changes. ``deploy/scripted_gaits.toml`` plays
the world's scripted trots (``world/scripted_gaits.py``): a fixed policy, so
its step costs show how much the physics alone scatters them.
"""
from __future__ import annotations

from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import Judgement, LevelInputs, LevelOutputs, LevelPlugin
from dacs_bus.readings import Readings

from ..abm.costs import RecentCosts, StepCounter
from .gait_drive import MODES
from .locomotion import SHORT, BodyCosts, quantized_state
from .scripted import check_script


@dataclass(frozen=True)
class GaitScriptParams(BodyCosts):
    gaits: dict = param({}, "per mode, its cycle of frames (4 leg commands each)")

    def __post_init__(self) -> None:
        gaits = self.gaits
        if set(gaits) != set(MODES):
            raise ValueError(f"gaits: expected a table with a cycle of frames for each of {list(MODES)}, "
                             f"got {sorted(gaits)}")
        for m in MODES:
            check_script(gaits[m], f"gaits.{m}")


class GaitScriptLevel(LevelPlugin):
    Params = GaitScriptParams
    commands = MODES
    bottom = True
    trace_fields = ("command", "state", "action", "judged", "r_e", "r_g", "r_s", "r_t", "performed", "work")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.gaits = {MODES.index(m): check_script(self.cfg.gaits[m]) for m in MODES}
        self.command, self.frame = None, 0
        self.steps = StepCounter()
        self.recent = RecentCosts(SHORT)
        self._pending: tuple | None = None  # (tick, command, r_e, r_s) of the transition into this tick

    def classify(self, sense: Readings) -> tuple[int, ...]:
        """The trace's state: the posture, as the locomotion ABM's ``posture`` features."""
        return quantized_state(sense, "posture")

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense = inputs.sense
        command = 0 if inputs.command is None else int(inputs.command)
        if command not in self.gaits:
            raise ValueError(f"command {command} not in 0..{len(MODES) - 1}")
        r_e, r_s = self.cfg.effort(sense), self.cfg.pain(sense)
        # the transition into this tick was made under the previous tick's command
        fresh = self.command is None or sense.reset
        self._pending = None if fresh else (inputs.tick, self.command, r_e, r_s)
        if command != self.command:
            self.command, self.frame = command, 0
        cycle = self.gaits[command]
        action = list(cycle[self.frame % len(cycle)])
        self.frame += 1
        row = {"command": command, "state": list(self.classify(sense)), "action": action,
               "judged": -1, "r_e": r_e, "r_g": 0.0, "r_s": r_s, "r_t": 0.0, "performed": False,
               "work": float(sense.work)}
        return LevelOutputs(action=action, report=r_e + r_s, telemetry=row)

    def learn(self, judgement: Judgement | None) -> dict:
        pending, self._pending = self._pending, None
        if pending is None or judgement is None:
            return {}
        tick, c, r_e, r_s = pending
        r_g, performed = float(judgement.r_g), bool(judgement.performed)
        r_t = r_e + r_g + r_s
        self.recent.add(self.steps.feed(tick, c, r_t, performed))
        return {"judged": c, "r_g": r_g, "r_t": r_t, "performed": performed, "progress": self.recent.line()}

    def state_dict(self) -> dict:
        return {"command": self.command, "frame": self.frame, "steps": self.steps.state_dict(),
                "recent": self.recent.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.command, self.frame = state["command"], int(state["frame"])
        self.steps.load_state_dict(state["steps"])
        self.recent.load_state_dict(state["recent"])

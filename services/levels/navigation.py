"""The navigation ABM: learns to forage over the locomotion ABM (an adaptive level, ~100 lines).

* Commands (from the hunger drive above): ``seek_food``.
* Actions: the locomotion commands forward, backward, left, right.
* State: the food smell quantized (``sectors`` bearing sectors, the first
  centred straight ahead, and near or far), wall contact, cliff ahead, the
  substance under the body, and *stalled*: locomotion has made no step for
  ``stall_ticks`` (pushing against a slope's side or the mesa's face, which no
  wall sensor feels); no food in the world reads sector -1.
* r_s: ``-R_wall`` on each tick touching a wall, ``-R_fall`` on the tick the
  robot falls; r_e: the locomotion level's reported cost; r_g: the hunger drive's.
* Its own transitions end when the state changes, when locomotion has
  performed a step of the commanded mode, or after ``max_ticks``.
* It judges locomotion with the gait drive's net-progress judge
  (:class:`~services.levels.progress.LocomotionJudge`), so locomotion learns
  under it as it learned under the drive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from dacs_bus.params import param

from ..abm.abm import ABMParams
from ..abm.level import AdaptiveLevel
from .progress import MODES, FaultyThresholds, LocomotionJudge, NetProgressJudge, Thresholds

SUBSTANCES = ("ground", "mud", "ice", "water", "sand", "food")


@dataclass(frozen=True)
class NavigationParams(ABMParams):
    learner_kind: Literal["td"] = param("td", "the paper's rule (4 actions)")
    max_ticks: int = param(30, "the longest own transition, ticks", ge=1)
    below_steps: int = param(4, "an own transition ends once locomotion made this many steps", ge=1)
    sectors: int = param(8, "bearing sectors of the smell", ge=1)
    near_m: float = param(0.6, "food nearer than this reads 'near', m", gt=0)
    stall_ticks: int = param(12, "ticks without a locomotion step that read 'stalled'", ge=1)
    R_wall: float = param(2.0, "-r_s per tick touching a wall", ge=0)
    R_fall: float = param(50.0, "-r_s on the tick the robot falls", ge=0)
    R_g: float = param(1.0, "Eq. 15 for locomotion: r_g = -R_g for a transition that made no step", ge=0)
    step: Thresholds = param(Thresholds(), "what makes a locomotion step (as the gait drive's)")
    faulty: FaultyThresholds = param(FaultyThresholds(), "the step thresholds while an actuator has failed")


def smell_sector(bearing: float, distance: float, sectors: int) -> int:
    """The bearing's sector, 0 centred straight ahead, counting counter-clockwise; -1: no food."""
    if distance < 0:
        return -1
    width = 2 * math.pi / sectors
    return int(((bearing + width / 2) % (2 * math.pi)) // width) % sectors


class NavigationLevel(AdaptiveLevel):
    commands = ("seek_food",)
    actions = MODES
    Params = NavigationParams
    extra_fields = ("food_distance", "food_bearing", "eaten", "wall")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.judge = LocomotionJudge(self.cfg.R_g, NetProgressJudge(self.cfg.step, self.cfg.faulty))
        self.since_step = 0  # ticks since locomotion's last step (judged up to the last tick)

    def observe(self, sense) -> tuple:
        sub = SUBSTANCES.index(sense.substance) if sense.substance in SUBSTANCES else len(SUBSTANCES)
        near = 0 <= sense.food_distance < self.cfg.near_m
        return (smell_sector(sense.food_bearing, sense.food_distance, self.cfg.sectors), int(near),
                int(bool(sense.wall_contact)), int(bool(sense.cliff_ahead)), sub,
                int(self.since_step >= self.cfg.stall_ticks))

    def pain(self, sense) -> float:
        return -(self.cfg.R_wall if sense.wall_contact else 0.0) - (self.cfg.R_fall if sense.fell else 0.0)

    def judge_below(self, inputs, command, previous):
        j = self.judge(inputs.sense, previous, command)
        self.since_step = 0 if j.performed or inputs.sense.reset else self.since_step + 1
        return j, bool(j.performed)

    def telemetry(self, sense) -> dict:
        return {"food_distance": float(sense.food_distance), "food_bearing": float(sense.food_bearing),
                "eaten": int(sense.food_eaten), "wall": bool(sense.wall_contact)}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "judge": self.judge.state_dict(), "since_step": self.since_step}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.judge.load_state_dict(state["judge"])
        self.since_step = int(state["since_step"])

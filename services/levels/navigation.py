"""The navigation ABM: learns to forage over the locomotion ABM (an adaptive level, ~150 lines).

* Commands (from the hunger drive above): ``seek_food``.
* Actions: the locomotion commands forward, backward, left, right.
* State: the food smell quantized (``sectors`` bearing sectors, the first
  centred straight ahead, and near or far), wall contact, cliff ahead, and
  *stalled*: locomotion has made no step for ``stall_ticks`` (pushing against a
  slope's side or the mesa's face, which no wall sensor feels); no food in the
  world reads sector -1. A sector or the near/far edge is left only
  ``hysteresis`` of its width past its edge: the gait's sway flipped the
  state at an edge every tick or two, each flip ending a transition. (The
  substance under the body is not in it: a patch of mud was a region of new
  states learned from nothing, where the robot stayed.)
* r_s: ``-R_wall`` on each tick touching a wall, ``-R_fall`` on the tick the
  robot falls; r_e: the locomotion level's reported cost; r_g: the hunger drive's.
* Its own transitions end when the state changes, when locomotion has
  performed a step of the commanded mode, or after ``max_ticks``.
* It judges locomotion with the gait drive's net-progress judge
  (:class:`~services.levels.progress.LocomotionJudge`), so locomotion learns
  under it as it learned under the drive.
* With ``calibrate_shaping`` the weight of the hunger drive's potential is
  measured so that walking straight at the food costs nothing net
  (:mod:`services.abm.calibration`): the cost to go of a sector is then the
  same whatever distance it hides (docs/hierarchy.md has the measurements).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from dacs_bus.params import param

from ..abm.abm import ABMParams
from ..abm.calibration import ShapingCalibration
from ..abm.level import AdaptiveLevel
from .progress import MODES, JudgeParams
from . import rooms

FORWARD = MODES.index("forward")


@dataclass(frozen=True)
class NavigationParams(JudgeParams, ABMParams):
    learner_kind: Literal["td"] = param("td", "the paper's rule (4 actions)")
    learner: Mapping | Any = param(
        {"gamma": 1.0, "eta": 0.5, "q_init": -20.0, "trace_decay": 0.8},
        "the learner's parameters (learner.* below): gamma 1, the cost to the next meal undiscounted (a meal "
        "ends the episode, Eq. 6); traces carry a meal back along the path walked to it")
    shaping: float = param(1.0, "weight of the hunger drive's potential (-distance / 1 cm) until calibrated", ge=0)
    readapt_on_fault: bool = param(True, "when the faults reading changes, restart the learner's schedules and "
                                         "the shaping's calibration (it follows the lame gait)")
    max_ticks: int = param(30, "the longest own transition, ticks", ge=1)
    below_steps: int = param(4, "an own transition ends once locomotion made this many steps", ge=1)
    sectors: int = param(8, "bearing sectors of the smell", ge=1)
    near_m: float = param(0.6, "food nearer than this reads 'near', m", gt=0)
    hysteresis: float = param(0.2, "a smell sector (or near / far) is left only this fraction of its width past "
                                   "its edge (the gait's sway would flip the state at an edge)", ge=0, le=0.45)
    stall_ticks: int = param(12, "ticks without a locomotion step that read 'stalled'", ge=1)
    calibrate_shaping: bool = param(True, "weigh the potential so that walking straight at the food costs "
                                           "nothing net, measured on the gait as it is (services.abm.calibration)")
    R_wall: float = param(2.0, "-r_s per tick touching a wall", ge=0)
    R_fall: float = param(50.0, "-r_s on the tick the robot falls", ge=0)


def smell_sector(bearing: float, distance: float, sectors: int, last: int | None = None, h: float = 0.0) -> int:
    """The bearing's sector, 0 centred straight ahead, counting counter-clockwise; -1: no food.
    With ``last`` (the sector read before) the reading stays in it until the bearing is
    a fraction ``h`` of the sector's width past its edge."""
    if distance < 0:
        return -1
    width = 2 * math.pi / sectors
    if last is not None and last >= 0:
        off = (bearing - last * width + math.pi) % (2 * math.pi) - math.pi
        if abs(off) < width * (0.5 + h):
            return last
    return int(((bearing + width / 2) % (2 * math.pi)) // width) % sectors


def distance_band(distance: float, edges: tuple[float, ...], last: int | None = None, h: float = 0.0) -> int:
    """0 for the nearest band (below ``edges[0]``) up to ``len(edges)``; no food reads 0.
    With ``last`` (the band read before) the reading stays in it until ``distance``
    is a fraction ``h`` of the edge past it (edges are relative: log-spaced bands)."""
    if distance < 0:
        return 0
    if last is not None and 0 <= last <= len(edges):
        lo = edges[last - 1] * (1 - h) if last > 0 else 0.0
        hi = edges[last] * (1 + h) if last < len(edges) else float("inf")
        if lo <= distance < hi:
            return last
    return len(edges) - sum(distance < e for e in edges)


class NavigationLevel(AdaptiveLevel):
    commands = ("seek_food",)
    actions = MODES
    Params = NavigationParams
    extra_fields = ("food_distance", "food_bearing", "eaten", "wall")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.judge = self.cfg.locomotion_judge()
        self.since_step = 0  # ticks since locomotion's last step (judged up to the last tick)
        self.smell: list = []  # per command: the target's (sector, band) read at the last tick (hysteresis)
        self.calibration = ShapingCalibration(self.cfg.shaping)
        self.walking = False  # the move into this tick walked forward with the food ahead

    def targets(self, sense) -> tuple[tuple[float, float], ...]:
        """(bearing, distance) of what each command seeks (distance < 0: nothing)."""
        return ((sense.food_bearing, sense.food_distance),)

    def observe(self, sense) -> tuple:
        cfg = self.cfg
        h, targets = cfg.hysteresis, self.targets(sense)
        last = [(None, None)] * len(targets) if sense.reset or len(self.smell) != len(targets) else self.smell
        self.smell = [(smell_sector(b, d, cfg.sectors, s, h), distance_band(d, (cfg.near_m,), n, h))
                      for (b, d), (s, n) in zip(targets, last)]
        rest = (int(bool(sense.wall_contact)), int(bool(sense.cliff_ahead)), int(self.since_step >= cfg.stall_ticks))
        views = tuple((*smell, *rest) for smell in self.smell)
        return views if self.command_states else views[0]

    def step(self, inputs):
        # (not in on_faults: that runs on a checkpoint's load too, and a resumed run must continue exactly)
        if self.cfg.readapt_on_fault and [list(f) for f in inputs.sense.faults] != self.abm.faults:
            self.calibration.readapt()
        o = self.abm.open
        walking = (o is not None and o.u == FORWARD and len(self.smell) > o.command
                   and self.smell[o.command][0] == 0 and self.since_step < self.cfg.stall_ticks)
        out = super().step(inputs)
        self.walking = walking and self._judge_next is not None
        return out

    def learn(self, judgement):
        if self.cfg.calibrate_shaping and self.walking and judgement is not None and not judgement.performed:
            _, c, r_e, r_s = self._judge_next
            before, after = judgement.potentials[c] if len(judgement.potentials) > c else (0.0, 0.0)
            self.calibration.add(-self.weights.total(r_e, judgement.r_g, r_s), after - before)
            self.abm.shaping = self.calibration.weight
        return super().learn(judgement)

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
        return {**super().state_dict(), "judge": self.judge.state_dict(), "since_step": self.since_step,
                "smell": [list(x) for x in self.smell], "calibration": self.calibration.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.judge.load_state_dict(state["judge"])
        self.since_step = int(state["since_step"])
        smell = state.get("smell", [])
        self.smell = [tuple(x) for x in smell] if smell and isinstance(smell[0], list) else (
            [tuple(smell)] if smell else [])  # (a checkpoint before several commands: one (sector, band))
        if "calibration" in state:
            self.calibration.load_state_dict(state["calibration"])
        if self.cfg.calibrate_shaping:
            self.abm.shaping = self.calibration.weight


class RoomsNavigationLevel(NavigationLevel):
    """Local navigation in a world of rooms: ``seek_food`` and ``seek_door_k``
    (:mod:`services.levels.rooms`), one evaluation function per command, each on the
    state of its own target (the smell, or the k-th doorway's beacon), learned all
    at once from each transition when the level above judges every command."""
    commands = rooms.COMMANDS
    command_states = True
    short_names = ("food",) + tuple(f"door{k}" for k in range(rooms.DOORS))

    def targets(self, sense) -> tuple[tuple[float, float], ...]:
        return rooms.targets(sense)

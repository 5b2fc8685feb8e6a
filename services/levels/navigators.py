"""Fixed navigators to measure the navigation ABM against (same commands, same judge).

* ``navigation_steer``: the hand-written one: turn toward the smell until
  the food lies within 25 degrees of straight ahead, then walk forward;
  back off a wall; with no food in the world, turn left.
* ``navigation_random``: a uniformly random locomotion command per decision;
* ``navigation_steer_rooms``: the steer rule for a world of rooms: the same
  rule toward the commanded target (``seek_food``: the smell; ``seek_door_k``:
  the k-th doorway's beacon, :mod:`services.levels.rooms`).

Like the navigation ABM they decide when locomotion has performed a step of
the mode in force or after ``max_ticks``, and judge locomotion with the same
net-progress judge, so the three differ only in what they choose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin

from ..abm.learner import rng_state_from_wire, rng_state_to_wire
from .progress import MODES, JudgeParams
from .rooms import COMMANDS as ROOMS_COMMANDS
from .rooms import targets


@dataclass(frozen=True)
class NavigatorParams(JudgeParams):
    max_ticks: int = param(20, "the longest a decision is kept, ticks", ge=1)


AHEAD_DEG = 25.0  # steer: food within this of straight ahead means forward


class _Navigator(LevelPlugin):
    Params = NavigatorParams
    commands = ("seek_food",)
    actions = MODES
    trace_fields = ("command", "action", "performed_below", "food_distance", "eaten", "wall")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.judge = self.cfg.locomotion_judge()
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.down: list = []  # [(tick, action)] of the last two ticks
        self.since = 0
        self.command: int | None = None  # the command of the last decision

    def choose(self, sense, command: int = 0) -> int:
        raise NotImplementedError

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense, t = inputs.sense, inputs.tick
        prev = next((a for k, a in self.down if k == t - 2), None) if not sense.reset else None
        now = next((a for k, a in self.down if k == t - 1), None)
        j = self.judge(sense, prev, now)
        self.since += 1
        action = now
        command = int(inputs.command or 0)
        if (now is None or j.performed or self.since >= self.cfg.max_ticks or sense.reset
                or command != self.command):
            action, self.since, self.command = self.choose(sense, command), 0, command
        self.down = [x for x in self.down if x[0] == t - 1] + [(t, action)]
        row = {"command": command, "action": action, "performed_below": j.performed,
               "food_distance": float(sense.food_distance), "eaten": int(sense.food_eaten),
               "wall": bool(sense.wall_contact)}
        return LevelOutputs(action=action, r_g_below=j.r_g, performed_below=j.performed, verdicts_below=j.verdicts,
                            goals_below=j.goals, potentials_below=j.potentials,
                            report=float(inputs.report_below or 0.0), telemetry=row)

    def state_dict(self) -> dict:
        return {"judge": self.judge.state_dict(), "down": [list(x) for x in self.down], "since": self.since,
                "command": self.command, "rng": rng_state_to_wire(self.rng.bit_generator.state)}

    def load_state_dict(self, state: dict) -> None:
        self.judge.load_state_dict(state["judge"])
        self.down, self.since = [tuple(x) for x in state["down"]], int(state["since"])
        self.command = state.get("command")
        self.rng.bit_generator.state = rng_state_from_wire(state["rng"])


class SteerNavigator(_Navigator):
    def target(self, sense, command: int) -> tuple[float, float]:
        """(bearing, distance) of what ``command`` seeks."""
        return sense.food_bearing, sense.food_distance

    def choose(self, sense, command: int = 0) -> int:
        if sense.wall_contact:
            return MODES.index("backward")
        bearing, distance = self.target(sense, command)
        if distance < 0:
            return MODES.index("left")
        b = math.degrees(bearing)
        if abs(b) <= AHEAD_DEG:
            return MODES.index("forward")
        return MODES.index("left") if b > 0 else MODES.index("right")


class RandomNavigator(_Navigator):
    def choose(self, sense, command: int = 0) -> int:
        return int(self.rng.integers(len(MODES)))


class RoomsSteerNavigator(SteerNavigator):
    commands = ROOMS_COMMANDS

    def target(self, sense, command: int) -> tuple[float, float]:
        return targets(sense)[command]

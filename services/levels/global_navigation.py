"""Global navigation: the level between the hunger drive and local navigation in a world of rooms.

``navigation_global``, the learned one (an ABM, the paper's Fig. 2 third level):

* Commands (from the hunger drive): ``seek_food``.
* Actions: local navigation's commands (:data:`services.levels.rooms.COMMANDS`):
  ``seek_food`` and ``seek_door_k``; in a room only ``seek_food`` and the
  doorways of that room are allowed.
* State: the room the body is in and the room of the smell's source (the
  nearest food item): which doorway to take from which room toward which room.
* r_e: local navigation's reported cost; r_g: the hunger drive's (a tick without
  a meal costs R_g); no pain of its own (walls hurt the level that walks into
  them).
* Its own transitions end when the state changes (a doorway crossed, the food's
  room changed), when local navigation has performed the command, or after
  ``max_ticks``. It judges local navigation with
  :class:`~services.levels.rooms.DoorwayJudge`, for every command.

``navigation_planner``, the hand-written one to measure it against: from the
room graph, the first doorway of a shortest path to the food's room, or
``seek_food`` in it.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin

from ..abm.abm import ABMParams
from ..abm.level import AdaptiveLevel
from .rooms import COMMANDS, DOORS, SEEK_FOOD, DoorwayJudgeParams, RoomGraph, door_command, targets


@dataclass(frozen=True)
class GlobalNavigationParams(DoorwayJudgeParams, ABMParams):
    learner_kind: Literal["td"] = param("td", "the paper's rule")
    learner: Mapping | Any = param(
        {"gamma": 1.0, "eta": 0.5, "q_init": -300.0, "trace_decay": 0.8},
        "the learner's parameters (learner.* below): gamma 1, the cost to the next meal undiscounted; q_init "
        "about a meal's cost from the food's room, so an untried doorway is tried before a tried bad one")
    max_ticks: int = param(200, "the longest own transition, ticks", ge=1)


class GlobalNavigationLevel(AdaptiveLevel):
    commands = ("seek_food",)
    actions = COMMANDS
    Params = GlobalNavigationParams
    extra_fields = ("room", "food_room", "eaten")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.judge = self.cfg.doorway_judge()
        self.graph = RoomGraph([])

    def observe(self, sense) -> tuple:
        if len(sense.doorways[:DOORS]) != len(self.graph.doors):  # the map, once (a world's first DOORS)
            self.graph = RoomGraph.of(sense)
            self.abm.learner.forget_allowed()
        return int(sense.room), int(sense.food_room)

    def allowed(self, state) -> Any:
        room = state[0]
        return None if room < 0 else [SEEK_FOOD] + [door_command(k) for k in self.graph.doors_of(room)]

    def judge_below(self, inputs, command, previous):
        j = self.judge(inputs.sense, previous, self.graph)
        return j, bool(j.performed)

    def telemetry(self, sense) -> dict:
        return {"room": int(sense.room), "food_room": int(sense.food_room), "eaten": int(sense.food_eaten)}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "judge": self.judge.state_dict(), "graph": [list(d) for d in self.graph.doors]}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.judge.load_state_dict(state["judge"])
        self.graph = RoomGraph(state["graph"])


class GlobalPlanner(LevelPlugin):
    """``navigation_planner``: the shortest path in rooms, hand-written."""
    Params = DoorwayJudgeParams
    commands = ("seek_food",)
    actions = COMMANDS
    trace_fields = ("action", "performed_below", "room", "food_room", "eaten")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.judge = self.cfg.doorway_judge()
        self.down: list = []  # [(tick, action)] of the last two ticks
        self.last: int | None = None

    @staticmethod
    def choose(sense, graph: RoomGraph) -> int:
        room, goal = int(sense.room), int(sense.food_room)
        if room < 0 or goal < 0:
            return SEEK_FOOD
        k = graph.first_door(room, goal, [d for _, d in targets(sense)[1:]])
        return SEEK_FOOD if k is None else door_command(k)

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense, t = inputs.sense, inputs.tick
        graph = RoomGraph.of(sense)
        continuous = self.last == t - 1 and not sense.reset
        judged = next((a for k, a in self.down if k == t - 2), None) if continuous else None  # in force at t - 1
        j = self.judge(sense, judged, graph)
        action = self.choose(sense, graph)
        self.down, self.last = [x for x in self.down if x[0] == t - 1] + [(t, action)], t
        row = {"action": action, "performed_below": j.performed, "room": int(sense.room),
               "food_room": int(sense.food_room), "eaten": int(sense.food_eaten)}
        return LevelOutputs(action=action, r_g_below=j.r_g, performed_below=j.performed, verdicts_below=j.verdicts,
                            goals_below=j.goals, potentials_below=j.potentials,
                            report=float(inputs.report_below or 0.0), telemetry=row)

    def state_dict(self) -> dict:
        return {"judge": self.judge.state_dict(), "down": [list(x) for x in self.down], "last": self.last}

    def load_state_dict(self, state: dict) -> None:
        self.judge.load_state_dict(state["judge"])
        self.down, self.last = [tuple(x) for x in state["down"]], state["last"]

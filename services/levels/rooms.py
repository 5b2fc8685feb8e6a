"""Rooms and doorways for the levels above local navigation: the commands, the room graph, the judge.

In a world of rooms (``world/rooms.toml``) the local navigation level takes the
commands :data:`COMMANDS`: ``seek_food`` (walk to the smell's source) and
``seek_door_k`` (walk through the world's k-th doorway, a beacon the body
senses: ``doorways`` in the readings). A level above it (the learned global
navigation ABM or the hand-written planner) judges it with
:class:`DoorwayJudge`, for every command at once so that it may learn all of
them from each transition:

* ``seek_food`` is performed on a tick the robot eats; ``seek_door_k`` on a tick
  its body centre passes from one of doorway k's rooms into the other;
* r_g = 0 then, else -R_g (Eq. 15): the cost of a command is the time it takes;
* the shaping potential of each command, ``Phi = -distance / shaping_m`` to its
  target (0 once performed, and where the target is absent). The smell's
  distance jumps when the nearest item changes (one eaten, one coming back): as
  in the hunger drive the potential stays continuous over a jump, which is no
  progress of the robot's.

:class:`RoomGraph` is the room adjacency the ``doorways`` readings give (each
doorway names its two rooms); :meth:`RoomGraph.first_door` is the hand-written
planner's rule: the first doorway of a shortest path in rooms.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import Judgement

from ..abm.reinforcement import goal_reinforcement

DOORS = 4  # doorways a local navigation level can be sent through (a world's first four)
COMMANDS = ("seek_food",) + tuple(f"seek_door_{k}" for k in range(DOORS))
SEEK_FOOD = 0


def door_command(k: int) -> int:
    """The command that seeks doorway ``k``."""
    return 1 + k


def targets(sense) -> tuple[tuple[float, float], ...]:
    """(bearing rad, distance m) of each command's target, :data:`COMMANDS`' order; a
    doorway the world lacks reads distance -1 (nothing there)."""
    doors = [(float(b), float(d)) for b, d, _, _ in sense.doorways[:DOORS]]
    doors += [(0.0, -1.0)] * (DOORS - len(doors))
    return ((sense.food_bearing, sense.food_distance), *doors)


class RoomGraph:
    """Rooms joined by doorways: ``doors[k] = (room_a, room_b)``."""

    def __init__(self, doors: Sequence[tuple[int, int]]):
        self.doors = [(int(a), int(b)) for a, b in doors][:DOORS]

    @classmethod
    def of(cls, sense) -> "RoomGraph":
        return cls([(a, b) for _, _, a, b in sense.doorways])

    def doors_of(self, room: int) -> list[int]:
        """The doorways of ``room``."""
        return [k for k, ab in enumerate(self.doors) if room in ab]

    def through(self, k: int, room: int) -> int:
        """The room doorway ``k`` leads to from ``room``."""
        a, b = self.doors[k]
        return b if room == a else a

    def hops(self, start: int) -> dict[int, int]:
        """Rooms reachable from ``start`` and their distance in doorways (breadth first)."""
        dist, todo = {start: 0}, deque([start])
        while todo:
            r = todo.popleft()
            for k in self.doors_of(r):
                n = self.through(k, r)
                if n not in dist:
                    dist[n] = dist[r] + 1
                    todo.append(n)
        return dist

    def best_doors(self, room: int, goal: int) -> list[int]:
        """The doorways of ``room`` that begin a shortest path in rooms to ``goal``
        (none when ``goal`` is ``room`` or cannot be reached)."""
        to_goal = self.hops(goal)
        if room == goal or room not in to_goal:
            return []
        return [k for k in self.doors_of(room) if to_goal.get(self.through(k, room)) == to_goal[room] - 1]

    def first_door(self, room: int, goal: int, distances: Sequence[float] = ()) -> int | None:
        """The doorway to take from ``room`` toward ``goal``: of :meth:`best_doors` the
        nearer by ``distances``, else the lower index; None when there is none."""
        best = self.best_doors(room, goal)
        return min(best, key=lambda k: (distances[k] if k < len(distances) else 0.0, k)) if best else None


@dataclass(frozen=True)
class DoorwayJudgeParams:
    """How a level above local navigation judges it (:class:`DoorwayJudge`)."""
    R_g: float = param(1.0, "Eq. 15: r_g = -R_g for a tick that performed no command", ge=0)
    shaping_m: float = param(0.01, "the potentials' length scale, m: Phi = -distance / shaping_m", gt=0)
    jump_m: float = param(0.1, "a change of the smell's distance larger than this in one tick is no progress "
                               "of the robot's (an item came back nearer): no potential difference for it", gt=0)

    def doorway_judge(self) -> "DoorwayJudge":
        return DoorwayJudge(self)


class DoorwayJudge:
    """Each tick, the verdict on local navigation's move into it for every command."""

    def __init__(self, cfg: DoorwayJudgeParams):
        self.cfg = cfg
        self.room: int | None = None  # the room at the last tick
        self.phi: list[float] = []    # each command's potential at the last tick
        self.offset = 0.0             # added to the smell's potential since a jump (continuity)

    def _phi(self, sense) -> list[float]:
        return [0.0 if d < 0 else -d / self.cfg.shaping_m for _, d in targets(sense)]

    def verdicts(self, sense, graph: RoomGraph) -> tuple[bool, ...]:
        """Per command: performed by the move into this tick (from the last tick's room)."""
        crossed = [self.room is not None and sense.room >= 0 and self.room != sense.room
                   and {self.room, sense.room} == set(ab) for ab in graph.doors]
        crossed += [False] * (DOORS - len(crossed))
        return (sense.food_eaten > 0, *crossed)

    def __call__(self, sense, judged: int | None, graph: RoomGraph) -> Judgement:
        """``judged``: the command in force over the move into this tick (None: no move
        to judge: the first tick, a restart or a reset)."""
        phi, out = self._phi(sense), Judgement()
        if judged is not None and self.phi:
            verdicts = self.verdicts(sense, graph)
            if not verdicts[SEEK_FOOD] and abs(phi[0] + self.offset - self.phi[0]) * self.cfg.shaping_m > self.cfg.jump_m:
                self.offset = self.phi[0] - phi[0]
            after = [phi[0] + self.offset, *phi[1:]]
            goals = tuple(goal_reinforcement(v, self.cfg.R_g) for v in verdicts)
            out = Judgement(r_g=goals[judged], performed=verdicts[judged], verdicts=verdicts, goals=goals,
                            potentials=tuple((b, 0.0 if v else a) for b, a, v in zip(self.phi, after, verdicts)))
        if judged is None or out.verdicts[:1] == (True,):
            self.offset = 0.0  # an episode of seek_food (meal to meal) starts at the potential itself
        self.room = int(sense.room)
        self.phi = [phi[0] + self.offset, *phi[1:]]
        return out

    def state_dict(self) -> dict:
        return {"room": self.room, "phi": list(self.phi), "offset": self.offset}

    def load_state_dict(self, state: dict) -> None:
        self.room = state["room"]
        self.phi, self.offset = [float(x) for x in state["phi"]], float(state["offset"])

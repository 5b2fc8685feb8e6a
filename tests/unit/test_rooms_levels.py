"""The levels of a world of rooms: the room graph, the doorway judge, the global level's
state and choices, local navigation's per-command states (no Zenoh, no PyBullet)."""
from __future__ import annotations

import math

from dacs_bus.harness import PluginHarness
from dacs_bus.plugin import Judgement
from dacs_bus.readings import Readings
from services.abm.abm import ABM, ABMParams
from services.levels.global_navigation import GlobalNavigationLevel, GlobalPlanner
from services.levels.navigation import RoomsNavigationLevel
from services.levels.navigators import RoomsSteerNavigator
from services.levels.progress import MODES
from services.levels.rooms import COMMANDS, DoorwayJudge, DoorwayJudgeParams, RoomGraph, door_command

# four rooms in a ring, as world/rooms.toml: 0 sw, 1 se, 2 nw, 3 ne; doorway k joins RING[k]
RING = [(0, 1), (1, 3), (3, 2), (2, 0)]


def at(room: int, food_room: int = -1, doors=((0.0, 1.0),) * 4, **kw) -> Readings:
    return Readings(room=room, food_room=food_room,
                    doorways=tuple((b, d, a, c) for (b, d), (a, c) in zip(doors, RING)), **kw)


def test_the_room_graph_gives_the_first_doorway_of_a_shortest_path():
    g = RoomGraph(RING)
    assert g.doors_of(0) == [0, 3] and g.through(0, 0) == 1 and g.through(0, 1) == 0
    assert g.hops(0) == {0: 0, 1: 1, 2: 1, 3: 2}
    assert g.first_door(0, 1) == 0 and g.first_door(0, 2) == 3 and g.first_door(1, 2) in (0, 1)
    assert g.first_door(0, 3, distances=[2.0, 0.0, 0.0, 1.0]) == 3  # two ways round: the nearer doorway
    assert g.first_door(0, 3, distances=[1.0, 0.0, 0.0, 2.0]) == 0
    assert g.first_door(2, 2) is None
    assert RoomGraph([(0, 1)]).first_door(0, 2) is None  # no way there


def test_the_doorway_judge_says_which_command_a_move_performed():
    judge = DoorwayJudge(DoorwayJudgeParams(shaping_m=0.5, jump_m=1.0))
    g = RoomGraph(RING)
    assert judge(at(0, food_distance=2.0), None, g) == Judgement()  # nothing to judge yet
    j = judge(at(1, food_distance=1.5, doors=((0.0, 0.5),) * 4), door_command(0), g)  # through doorway 0
    assert j.verdicts == (False, True, False, False, False) and j.performed and j.r_g == 0.0
    assert j.goals == (-1.0, 0.0, -1.0, -1.0, -1.0)
    assert j.potentials[0] == (-4.0, -3.0)        # the smell 2 m -> 1.5 m
    assert j.potentials[1] == (-2.0, 0.0)         # performed: 0 after
    assert j.potentials[2] == (-2.0, -1.0)        # doorway 1: 1 m -> 0.5 m
    j = judge(at(3, food_distance=1.4, doors=((0.0, 0.5),) * 4), 0, g)  # 1 -> 3: doorway 1, not seek_food
    assert j.verdicts == (False, False, True, False, False) and not j.performed and j.r_g == -1.0
    j = judge(at(3, food_distance=2.0, food_eaten=1, doors=((0.0, 0.5),) * 4), 0, g)  # the next item smelled
    assert j.verdicts[0] and j.performed and j.potentials[0] == (-2.8, 0.0)
    # the nearest item changes (one came back): 3 m more is no move of the robot's
    j = judge(at(3, food_distance=5.0), 0, g)
    assert j.potentials[0] == (-4.0, -4.0)
    j = judge(at(3, food_distance=4.5), 0, g)
    assert j.potentials[0] == (-4.0, -3.0)        # then the approach counts again


def test_the_global_level_sees_rooms_and_may_take_only_this_rooms_doorways():
    level = GlobalNavigationLevel({}, seed=0)
    assert level.observe(at(0, 3)) == (0, 3)
    assert level.allowed((0, 3)) == [0, door_command(0), door_command(3)]
    assert level.allowed((3, 3)) == [0, door_command(1), door_command(2)]
    assert level.allowed((-1, 3)) is None
    h = PluginHarness(level, above=True, below=True)
    for t in range(30):  # whatever it chooses, it is allowed
        assert h.step(at(2, 1), command=0 if t else None, report_below=-1.0 if t else None).action in (
            0, door_command(2), door_command(3))
        h.learn(Judgement(r_g=-1.0, verdicts=(False,), goals=(-1.0,)))


def test_the_planner_takes_the_doorway_toward_the_foods_room():
    g = RoomGraph(RING)
    assert GlobalPlanner.choose(at(0, 0), g) == 0
    assert GlobalPlanner.choose(at(0, 1), g) == door_command(0)
    assert GlobalPlanner.choose(at(0, 3, doors=((0, 2.0), (0, 1.0), (0, 1.0), (0, 1.0))), g) == door_command(3)
    assert GlobalPlanner.choose(at(0, -1), g) == 0  # no food: seek it


def test_local_navigation_senses_the_commanded_target():
    nav = RoomsNavigationLevel({}, seed=0)
    views = nav.observe(at(0, food_bearing=0.0, food_distance=2.0,
                           doors=((math.radians(90), 0.3), (math.radians(180), 2.0), (0.0, 1.0), (0.0, 1.0))))
    assert len(views) == len(COMMANDS)
    assert views[0][:2] == (0, 1) and views[1][:2] == (2, 0) and views[2][:2] == (4, 1)
    steer = RoomsSteerNavigator({}, seed=0)
    s = at(0, food_bearing=math.radians(90), food_distance=2.0, doors=((0.0, 1.0),) * 4)
    assert steer.choose(s, 0) == MODES.index("left") and steer.choose(s, door_command(1)) == MODES.index("forward")


def test_one_transition_teaches_every_command_on_its_own_states():
    """Per-command states: command 0 sees state (0,), command 1 (5,); one judged
    transition updates Q^0 at (0,) and Q^1 at (5,), each with its own r_g (eta 1,
    gamma 1, q_init 0: Q = r_t). Reverted to one shared state, Q^1 would be updated at
    ((0,), (5,)) and nothing at (5,)."""
    abm = ABM(ABMParams(learner={"eta": 1.0, "gamma": 1.0, "q_init": 0.0}, max_ticks=5), n_commands=2, n_actions=2, seed=0,
              per_command_states=True)
    u = abm.sense(0, 0, ((0,), (5,)), 0.0, 0.0)
    abm.judged(0.0, False)
    abm.sense(1, 0, ((1,), (6,)), 0.0, 0.0)  # command 0's state changed: the transition ends
    abm.judged(-1.0, False, verdicts=(False, True), goals=(-1.0, 0.0))
    q0, q1 = abm.learner.evaluations(0, (0,)), abm.learner.evaluations(1, (5,))
    assert q0[u] == -1.0 and q1[u] == 0.0 and abm.learner.visits(1, (5,)) == 1
    assert abm.learner.visits(1, (0,)) == 0
    # a change of another command's state alone does not end command 0's transition
    assert abm.sense(2, 0, ((1,), (7,)), 0.0, 0.0) == abm.open.u and abm.open.tick == 1

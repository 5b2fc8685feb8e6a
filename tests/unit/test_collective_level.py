"""The collective foraging level's pure logic: who holds which patch (spread, take-over on
a fault and on death, the share of a robot back), the item each robot goes for, the
commands and readings the drives steer by, and the level's inputs checked."""
from __future__ import annotations

import math

import pytest

from dacs_bus.codec import Sense
from dacs_bus.level_core import LevelCore
from dacs_bus.plugin import LevelInputs
from dacs_bus.readings import Readings, ReadingsError
from services.collective.allocator import allocate, choose_item
from services.collective.drives import ItemHunger, ItemSteerNavigator
from services.collective.level import CollectiveForaging, TeamSense
from dacs_bus.collective_runtime import CollectiveStepper
from services.collective.targets import ITEM_COMMANDS, SEEK_FOOD, item_command, retarget, target_item
from services.levels.progress import MODES

PATCHES = ((0, 1), (2, 3))


def items_at(xy, places, present=(True,) * 4):
    """A robot's food_items reading at ``xy`` facing +x."""
    return tuple((math.atan2(py - xy[1], px - xy[0]), math.hypot(px - xy[0], py - xy[1]), ok)
                 for (px, py), ok in zip(places, present))


PLACES = [(-2, 0.5), (-2, -0.5), (2, 0.5), (2, -0.5)]
WEST, EAST = (-1.5, 0.0), (1.5, 0.0)


def test_robots_spread_over_the_patches_even_when_both_start_nearer_one():
    near_west = {"r0": items_at((-0.8, 0.5), PLACES), "r1": items_at((-0.8, -0.5), PLACES)}
    held = allocate(["r0", "r1"], {"r0": True, "r1": True}, near_west, PATCHES, [None, None])
    assert held == ["r0", "r1"]  # the west patch to the first, the east one to the other
    apart = {"r0": items_at(EAST, PLACES), "r1": items_at(WEST, PLACES)}
    assert allocate(["r0", "r1"], {"r0": True, "r1": True}, apart, PATCHES, [None, None]) == ["r1", "r0"]


def test_holdings_stay_while_nothing_changes():
    # r0 now stands by the east patch it does not hold: no reshuffle
    items = {"r0": items_at(EAST, PLACES), "r1": items_at(WEST, PLACES)}
    assert allocate(["r0", "r1"], {"r0": True, "r1": True}, items, PATCHES, ["r0", "r1"]) == ["r0", "r1"]


def test_a_crippled_or_dead_robots_patch_goes_to_a_teammate_and_back_when_it_is_able():
    items = {"r0": items_at(WEST, PLACES), "r1": items_at(EAST, PLACES)}
    held = allocate(["r0", "r1"], {"r0": False, "r1": True}, items, PATCHES, ["r0", "r1"])
    assert held == ["r1", "r1"]
    # able again (its fault cleared, its processes back): it gets the patch nearest to it
    assert allocate(["r0", "r1"], {"r0": True, "r1": True}, items, PATCHES, held) == ["r0", "r1"]
    assert allocate(["r0", "r1"], {"r0": False, "r1": False}, items, PATCHES, held) == [None, None]


def test_take_over_goes_to_the_least_loaded_then_the_nearest():
    places = PLACES + [(0, 2.5), (0, -2.5)]
    patches = ((0, 1), (2, 3), (4,), (5,))
    pos = {"r0": (-2, 0), "r1": (2, 0), "r2": (0, 2), "r3": (0, -2)}
    items = {r: items_at(xy, places, (True,) * 6) for r, xy in pos.items()}
    robots = list(pos)
    held = allocate(robots, dict.fromkeys(robots, True), items, patches, [None] * 4)
    assert held == ["r0", "r1", "r2", "r3"]
    # r2 dies: its patch (north) goes to one holding one patch, the nearest: r0 and r1 are
    # 2.5 m from it, r3 4.5 m; r0 comes first
    held = allocate(robots, {**dict.fromkeys(robots, True), "r2": False}, items, patches, held)
    assert held == ["r0", "r1", "r0", "r3"]
    # more robots than patches: the last ones hold none (they seek the nearest food)
    assert allocate(robots, dict.fromkeys(robots, True), items, patches[:2], [None, None]) == ["r0", "r1"]


def test_allocate_rejects_holders_that_do_not_fit():
    with pytest.raises(ValueError):
        allocate(["r0"], {"r0": True}, {"r0": items_at(WEST, PLACES)}, PATCHES, [None])


def test_choose_item_keeps_its_target_then_the_nearest_present_then_waits_off_the_place():
    here = items_at((-2, 0.45), PLACES, (False, True, True, True))  # just ate item 0, stands on it
    assert choose_item([0, 1], here, 0, clear_m=0.4) == 1  # the other item of its patch
    assert choose_item([0, 1], items_at((-2, 0), PLACES), 1, 0.4) == 1  # the last target while present
    assert choose_item([0, 1], items_at((-2, 0.3), PLACES), None, 0.4) == 0  # the nearest
    gone = items_at((-2, 0.45), PLACES, (False, False, True, True))
    assert choose_item([0, 1], gone, 0, 0.4) == 1  # wait by item 1's place, not on item 0's
    assert choose_item([0, 1], items_at((-2, -0.1), PLACES, (False, False, True, True)), 1, 0.4) == 0
    assert choose_item([], here, 0, 0.4) is None


def test_item_commands_and_retarget():
    assert ITEM_COMMANDS[0] == "seek_food" and item_command(None) == SEEK_FOOD
    assert target_item(item_command(3)) == 3 and ITEM_COMMANDS[item_command(3)] == "item3"
    with pytest.raises(ValueError):
        item_command(len(ITEM_COMMANDS))
    s = Readings(food_bearing=0.1, food_distance=0.7, food_items=((1.0, 2.0, True), (-1.0, 0.3, False)))
    assert retarget(s, SEEK_FOOD) is s
    t = retarget(s, item_command(0))
    assert (t.food_bearing, t.food_distance) == (1.0, 2.0) and t.food_items == s.food_items
    assert retarget(s, item_command(1)).food_distance == 0.3  # eaten: walk to its place ...
    assert retarget(s, item_command(1), wait_m=0.5).food_distance == -1.0  # ... and wait there
    with pytest.raises(ValueError, match="2 food items"):
        retarget(s, item_command(5))


def test_the_navigator_steers_by_the_commanded_item():
    nav = ItemSteerNavigator({}, seed=1)
    s = Readings(food_bearing=0.0, food_distance=1.0, food_items=((2.0, 1.5, True), (-2.0, 1.5, True)))
    assert nav.choose(s, SEEK_FOOD) == MODES.index("forward")
    assert nav.choose(s, item_command(0)) == MODES.index("left")
    assert nav.choose(s, item_command(1)) == MODES.index("right")
    assert ItemSteerNavigator.commands == ItemHunger.actions == CollectiveForaging.actions


def test_the_drive_passes_the_command_on_and_shapes_by_the_target():
    h = ItemHunger({"shaping_m": 0.01}, seed=1)
    s = Readings(food_distance=1.0, food_items=((0.0, 2.0, True),), food_eaten_items=())
    out = h.step(LevelInputs(tick=0, phase=0, sense=s, command=item_command(0)))
    assert out.action == item_command(0) and out.telemetry["command"] == 1
    assert h.phi == pytest.approx(-200.0)  # the target's 2 m, not the nearest food's 1 m
    out = h.step(LevelInputs(tick=1, phase=0, sense=s, command=None))
    assert out.action == SEEK_FOOD  # alone: the nearest food


def team(tick, robots, faults=None, items=None):
    faults = faults or {}
    return {r: Sense(tick=tick, robot=r, phase=0, readings=Readings(
        faults=faults.get(r, ()), food_items=(items or {}).get(r, items_at(WEST, PLACES))).to_wire())
        for r in robots}


def test_the_level_commands_each_robot_and_hands_over_a_crippled_robots_patch():
    lvl = CollectiveForaging({"robots": ["r0", "r1"], "patches": [[0, 1], [2, 3]], "patience_ticks": 0}, seed=0)
    st = CollectiveStepper(team_core(lvl), ["r0", "r1"])
    for s in team(0, ["r0", "r1"]).values():
        st.put(s)
    ev = st.advance()
    assert ev.tick == 0 and ev.row["holders"] == [0, 1]
    assert [ev.cmds[r].command for r in ("r0", "r1")] == [item_command(0), item_command(2)]
    for s in team(1, ["r0", "r1"], faults={"r0": ((0, "h"),)}).values():
        st.put(s)
    ev = st.advance()
    assert ev.row["holders"] == [1, 1] and ev.row["r0.able"] is False
    assert ev.cmds["r0"].command == SEEK_FOOD and target_item(ev.cmds["r1"].command) in (0, 1, 2, 3)
    for s in team(2, ["r0", "r1"]).values():
        st.put(s)
    ev = st.advance(gone=frozenset({"r1"}))  # r1's processes gone: everything to r0
    assert ev.row["holders"] == [0, 0] and ev.row["r1.able"] is False
    assert lvl.holdings() == {"r0": [0, 1], "r1": []}
    state = lvl.state_dict()
    again = CollectiveForaging({"robots": ["r0", "r1"], "patches": [[0, 1], [2, 3]], "patience_ticks": 0}, seed=0)
    again.load_state_dict(state)
    assert again.holdings() == lvl.holdings()


def test_a_crippled_robot_keeps_its_patch_while_it_eats_there_then_hands_it_over():
    lvl = CollectiveForaging({"robots": ["r0", "r1"], "patches": [[0, 1], [2, 3]], "patience_ticks": 10}, seed=0)
    hurt = ((0, "h"),)

    def tick(t, ate=()):
        s = {r: Readings(faults=hurt if r == "r0" and t > 0 else (), food_items=items_at(WEST, PLACES),
                         food_eaten_items=ate if r == "r0" else ()) for r in ("r0", "r1")}
        return lvl.step(LevelInputs(tick=t, phase=0, sense=TeamSense(s))).telemetry["holders"]

    assert tick(0) == [0, 1]
    assert all(tick(t) == [0, 1] for t in range(1, 10))  # crippled at tick 1: 10 ticks of patience
    assert tick(10, ate=(1,)) == [0, 1]  # a meal at its patch: 10 more
    assert all(tick(t) == [0, 1] for t in range(11, 20))
    assert tick(20, ate=(2,)) == [1, 1]  # a meal elsewhere does not count: r1 takes over
    assert tick(21) == [1, 1]


def test_the_stepper_waits_for_every_robots_sense_and_rejects_bad_inputs():
    lvl = CollectiveForaging({"robots": ["r0", "r1"], "patches": [[0, 1], [2, 3]]}, seed=0)
    st = CollectiveStepper(team_core(lvl), ["r0", "r1"], reject_inputs=True)
    senses = team(0, ["r0", "r1"])
    st.put(senses["r0"])
    assert st.advance() is None  # r1's sense(0) not in yet
    st.put(senses["r1"])
    first = st.advance()
    assert not st.put(senses["r0"])  # a tick done
    bad = team(1, ["r0", "r1"], items={"r0": items_at(WEST, PLACES)[:2], "r1": items_at(WEST, PLACES)})
    for s in bad.values():
        st.put(s)
    ev = st.advance()  # r0 reports 2 items, the patches name item 3: rejected, the commands hold
    assert ev.rejected and "item 3" in ev.rejected
    assert {r: c.command for r, c in ev.cmds.items()} == {r: c.command for r, c in first.cmds.items()}
    broken = Sense(tick=2, robot="r0", phase=0, readings={"food_items": "no"})
    st.put(broken)
    st.put(team(2, ["r1"])["r1"])
    assert "ReadingsError" in st.advance().rejected
    with pytest.raises(ReadingsError):
        strict = CollectiveStepper(team_core(CollectiveForaging(
            {"robots": ["r0"], "patches": [[0]]}, seed=0)), ["r0"])
        strict.put(Sense(tick=0, robot="r0", phase=0, readings={"food_items": "no"}))
        strict.advance()


@pytest.mark.parametrize("params, what", [
    ({"robots": [], "patches": [[0]]}, "robots"),
    ({"robots": ["r0"], "patches": []}, "patches"),
    ({"robots": ["r0"], "patches": [[0, 1], [1]]}, "distinct"),
    ({"robots": ["r0"], "patches": [[0]], "clear_m": -1}, "clear_m"),
])
def test_bad_parameters_name_the_field(params, what):
    with pytest.raises(ValueError, match=what):
        CollectiveForaging(params, seed=0)


def team_core(plugin):
    from dacs_bus.collective_runtime import TeamCore

    return TeamCore(plugin, "_collective", "forage", None)


def test_team_sense_defaults_to_nobody_gone():
    assert TeamSense({}).gone == frozenset()
    assert isinstance(team_core(CollectiveForaging({"robots": ["r0"], "patches": [[0]]}, 0)),
                      LevelCore)

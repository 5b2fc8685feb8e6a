"""Rooms and doorways (a map for global navigation): the world file's [[rooms]] / [[doorways]],
their readings (room, doorways, food_room) and world/rooms.toml walked with the real physics."""

import dataclasses
import json
import math
import tomllib

import msgpack
import pytest

from dacs_bus.readings import ROOMS, Readings, ReadingsError
from world import Simulation, WorldFileError, bundled_world, load_world_file, parse_world
from world.scripted_gaits import GAITS
from world.sensors import wrap_angle
from world.worldfile import NO_ROOM, Doorway, Food, RobotStart, Room, WorldSpec

ANCHOR = load_world_file(bundled_world("flat_anchor_no_traction"))
ROOMS_WORLD = load_world_file(bundled_world("rooms"))
TWO = """
[[rooms]]
name = "west"
region = [-3.0, 0.0, -3.0, 3.0]
[[rooms]]
name = "east"
region = [0.0, 3.0, -3.0, 3.0]
"""


def write(tmp_path, text, name="w.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def walk(sim, ticks, gait="forward"):
    return [sim.step({"r0": GAITS[gait][t % 4]})["r0"] for t in range(ticks)]


# ---------------------------------------------------------------- the world file

def test_rooms_and_doorways_parse_in_file_order():
    spec = parse_world({"rooms": [{"name": "west", "region": [-3, 0, -3, 3]},
                                  {"name": "east", "region": [0, 3, -3, 3]}],
                        "doorways": [{"center": [0, 2.1], "rooms": ["east", "west"]}]})
    assert spec.rooms == (Room("west", (-3.0, 0.0, -3.0, 3.0)), Room("east", (0.0, 3.0, -3.0, 3.0)))
    assert spec.doorways == (Doorway((0.0, 2.1), (1, 0), (-1.0, 0.0)),)  # room indices, as named; across east -> west
    assert WorldSpec().rooms == () and WorldSpec().doorways == ()
    assert parse_world({"doorways": []}).doorways == ()                 # no doorways: no rooms needed


def test_room_at_is_half_open_so_a_shared_edge_is_one_rooms():
    spec = ROOMS_WORLD                                                    # sw, se, nw, ne
    assert [r.name for r in spec.rooms] == ["sw", "se", "nw", "ne"]
    assert spec.room_at(-1.5, -1.5) == 0 and spec.room_at(1.5, 1.5) == 3
    assert spec.room_at(0.0, -1.0) == 1                                   # x = 0: the eastern room's
    assert spec.room_at(-1.0, 0.0) == 2                                   # y = 0: the northern room's
    assert spec.room_at(0.0, 0.0) == 3 and spec.room_at(-3.0, -3.0) == 0
    assert spec.room_at(3.0, 1.0) == spec.room_at(1.0, 3.0) == spec.room_at(9.0, 0.0) == NO_ROOM == -1
    overlap = dataclasses.replace(spec, rooms=(Room("a", (0, 2, 0, 2)), Room("b", (1, 3, 1, 3))))
    assert overlap.room_at(1.5, 1.5) == 0 and overlap.room_at(2.5, 2.5) == 1  # the first that holds it


BAD = [
    (TWO + '[[rooms]]\nname = "west"\nregion = [3, 4, 0, 1]\n', "rooms[2].name", "a room name not used before"),
    ('[[rooms]]\nname = "a"\nregion = [1, 1, 0, 1]\n', "rooms[0].region", "xmin < xmax"),
    ('[[rooms]]\nname = "a"\nregion = [0, 1, 2, 1]\n', "rooms[0].region", "ymin < ymax"),
    ('[[rooms]]\nname = "a"\nregion = [0, 1, 0]\n', "rooms[0].region", "4 numbers"),
    ('[[rooms]]\nname = "a"\n', "rooms[0].region", "required"),
    ('[[rooms]]\nname = "a"\nregion = [0, 1, 0, 1]\ncolour = 1\n', "rooms[0].colour", "unknown key"),
    (TWO + '[[doorways]]\ncenter = [0, 0]\nrooms = ["west", "hall"]\n', "doorways[0].rooms[1]",
     "the name of a room of [[rooms]] (west, east)"),
    (TWO + '[[doorways]]\ncenter = [0, 0]\nrooms = ["west", "west"]\n', "doorways[0].rooms", "two different rooms"),
    (TWO + '[[doorways]]\ncenter = [0, 0]\nrooms = ["west"]\n', "doorways[0].rooms", "a list of 2 room names"),
    (TWO + '[[doorways]]\ncenter = [0, 0]\n', "doorways[0].rooms", "required"),
    (TWO + '[[doorways]]\ncenter = [0.2, 0]\nrooms = ["west", "east"]\n', "doorways[0].center",
     "a point within 0.15 m of both rooms' regions (west: [-3.0, 0.0, -3.0, 3.0])"),
    (TWO + '[[doorways]]\ncenter = [0, 3.2]\nrooms = ["west", "east"]\n', "doorways[0].center", "within 0.15 m"),
    ('[[doorways]]\ncenter = [0, 0]\nrooms = ["west", "east"]\n', "rooms", "[[rooms]] for the [[doorways]]"),
    ("doorways = 3\n" + TWO, "doorways", "array of tables"),
]


@pytest.mark.parametrize("text, field, expected", BAD)
def test_bad_rooms_and_doorways_name_file_field_and_expectation(tmp_path, text, field, expected):
    path = write(tmp_path, text)
    with pytest.raises(WorldFileError) as info:
        load_world_file(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: {field}:") and "expected" in msg and expected in msg, msg


def test_a_doorway_centre_a_wall_thickness_off_a_room_is_fine():
    spec = parse_world(dict(tomllib.loads(TWO), doorways=[{"center": [0.15, 1.0], "rooms": ["west", "east"]}]))
    assert spec.doorways[0].rooms == (0, 1)


# ---------------------------------------------------------------- the readings

HALLS = (Room("a", (-2.0, 0.3, -2.0, 2.0)), Room("b", (0.3, 2.0, -2.0, 2.0)))


def halls(food, start=(0.0, 0.0), yaw=0.0) -> WorldSpec:
    return dataclasses.replace(ANCHOR, rooms=HALLS, doorways=(Doorway((0.3, 1.0), (0, 1)),), food=food,
                               robots=(RobotStart("r0", start, yaw),))


def test_room_doorway_and_food_room_readings_on_a_known_layout():
    food = Food(items=((0.55, 0.0), (-3.0, 0.0)), radius=0.15, respawn="never")   # in b; in no room
    with Simulation(halls(food, yaw=90.0)) as s:                         # r0 at (0, 0) facing +y
        r = s.readings("r0")
        assert r["room"] == 0 and r["food_room"] == 1
        (bearing, dist, a, b), = r["doorways"]
        # the beacon: 0.5 m past the doorway's centre (0.3, 1), on the far side (room 1's)
        assert (a, b) == (0, 1) and dist == pytest.approx(math.hypot(0.8, 1.0), abs=3e-3)
        assert bearing == pytest.approx(math.atan2(1.0, 0.8) - math.pi / 2, abs=3e-3) and bearing < 0  # to the right
        assert msgpack.unpackb(msgpack.packb(r)) == r and json.loads(json.dumps(r)) == r
    with Simulation(halls(food)) as s:                                   # facing +x: onto the item
        run = walk(s, 40)
        ate = next(t for t, r in enumerate(run) if r["food_eaten"])
        assert all(r["food_room"] == 1 for r in run[:ate]) and run[ate]["food_room"] == -1  # left: (-3, 0)
        assert run[ate]["room"] == 1 and run[0]["room"] == 0           # through the edge at x = 0.3
        r = run[-1]
        x, y, yaw = r["pose"][0], r["pose"][1], r["pose"][5]
        bx = 0.3 - 0.5  # in room 1 now: the beacon is on room 0's side
        assert r["doorways"] == [[wrap_angle(math.atan2(1.0 - y, bx - x) - yaw), math.hypot(bx - x, 1.0 - y), 0, 1]]


def test_food_room_is_minus_one_with_no_food_present():
    with Simulation(halls(Food(items=((0.55, 0.0),), radius=0.15, respawn="never"))) as s:
        run = walk(s, 40)
        ate = next(t for t, r in enumerate(run) if r["food_eaten"])
        assert run[ate - 1]["food_room"] == 1 and run[ate]["food_room"] == -1 and run[ate]["food_distance"] == -1.0
    with Simulation(halls(None)) as s:
        r = s.readings("r0")
        assert (r["room"], r["food_room"], len(r["doorways"])) == (0, -1, 1)


def test_a_world_without_rooms_sends_no_room_readings():
    with Simulation(dataclasses.replace(ANCHOR, robots=(RobotStart("r0", (0.0, 0.0), 0.0),))) as s:
        for r in (s.readings("r0"), walk(s, 1)[0]):
            assert not set(ROOMS) & set(r)
            sense = Readings.from_wire(r)
            assert (sense.room, sense.doorways, sense.food_room) == (-1, (), -1)
            assert not set(ROOMS) & set(sense.to_wire())


def test_real_room_readings_pass_and_come_back_unchanged():
    with Simulation(ROOMS_WORLD) as s:
        for wire in [s.readings("r0")] + walk(s, 3):
            r = Readings.from_wire(wire)
            assert r.room == 0 and r.food_room in (1, 2) and len(r.doorways) == 4
            assert [d[2:] for d in r.doorways] == [(0, 1), (1, 3), (3, 2), (2, 0)]
            assert Readings.from_wire(r.to_wire()) == r and r.to_wire().keys() >= wire.keys()


BASE = Readings().to_wire()


def test_room_readings_round_trip_and_are_optional():
    r = Readings(room=2, doorways=((0.5, 1.25, 0, 1), (-3.0, 0.0, 1, 3)), food_room=-1)
    wire = r.to_wire()
    assert wire["room"] == 2 and wire["doorways"] == [[0.5, 1.25, 0, 1], [-3.0, 0.0, 1, 3]] and wire["food_room"] == -1
    assert Readings.from_wire(wire) == r
    assert Readings.from_wire(dict(BASE, room=0, doorways=[[1, 2, 0, 1]], food_room=3)).doorways == ((1.0, 2.0, 0, 1),)
    assert Readings.from_wire(dict(BASE, doorways=(), room=-1)).doorways == ()
    assert not set(ROOMS) & set(BASE)                                    # defaults: not sent


@pytest.mark.parametrize("field,value", [
    ("room", -2), ("room", 1.0), ("room", True), ("room", "sw"),
    ("food_room", -2), ("food_room", None),
    ("doorways", 3), ("doorways", [[0.0, 1.0, 0]]), ("doorways", [[0.0, -1.0, 0, 1]]),
    ("doorways", [[math.nan, 1.0, 0, 1]]), ("doorways", [[0.0, math.inf, 0, 1]]), ("doorways", [["n", 1.0, 0, 1]]),
    ("doorways", [[0.0, 1.0, 0, True]]), ("doorways", [[0.0, 1.0, 0, 1.0]]), ("doorways", [[0.0, 1.0, -1, 1]]),
    ("doorways", [[0.0, 1.0, 2, 2]]), ("doorways", [[0.0, 1.0, 0, 1], 5]),
])
def test_a_bad_room_reading_is_refused_naming_its_field(field, value):
    with pytest.raises(ReadingsError, match=f"readings field '{field}': expected"):
        Readings.from_wire(dict(BASE, **{field: value}))


# ---------------------------------------------------------------- world/rooms.toml, walked

def test_rooms_world_layout():
    spec = ROOMS_WORLD
    assert [d.center for d in spec.doorways] == [(0.0, -2.1), (2.1, 0.0), (0.0, 2.1), (-2.1, 0.0)]
    assert [d.rooms for d in spec.doorways] == [(0, 1), (1, 3), (3, 2), (2, 0)]    # a ring
    assert spec.room_at(*spec.robots[0].position) == 0 and spec.robots[0].yaw_deg == 0.0
    assert [spec.room_at(*f) for f in spec.food.items] == [1]
    assert not (spec.ramps or spec.plateaus or spec.cliffs or spec.substances)
    with Simulation(spec) as s:
        for d in spec.doorways:                       # a 0.9 m gap, centred on the doorway
            assert not s.terrain.blocked(*d.center, 0.44) and s.terrain.blocked(*d.center, 0.46)
        assert s.terrain.blocked(0.0, -1.0, 0.0) and s.terrain.blocked(-1.0, 0.0, 0.0)  # the inner walls
        assert s.terrain.blocked(0.0, 0.0, 0.0)


@pytest.mark.parametrize("start, yaw, into", [
    ((-1.0, -2.1), 0.0, 1),       # sw -> se through (0, -2.1), facing +x
    ((-2.1, -1.0), 90.0, 2),      # sw -> nw through (-2.1, 0), facing +y
])
def test_the_forward_trot_walks_through_a_doorway_into_the_next_room(start, yaw, into):
    spec = dataclasses.replace(ROOMS_WORLD, robots=(RobotStart("r0", start, yaw),))
    with Simulation(spec) as s:
        r = s.readings("r0")
        assert r["room"] == 0
        door = next(d for d in r["doorways"] if d[2:] in ([0, into], [into, 0]))
        assert door[0] == pytest.approx(0.0, abs=0.01) and door[1] == pytest.approx(1.5, abs=0.01)  # ahead, 1 m + 0.5
        run = walk(s, 80)
        rooms = [r["room"] for r in run]
        through = rooms.index(into)
        assert set(rooms[:through]) == {0} and set(rooms[through:]) == {into}   # once, and stays
        assert not any(r["wall_contact"] for r in run)
        ahead = math.radians(yaw)
        gone = [(r["pose"][0] - start[0]) * math.cos(ahead) + (r["pose"][1] - start[1]) * math.sin(ahead) for r in run]
        assert gone[-1] > 1.5 and gone[-1] > gone[-20] + 0.3           # still walking, 0.5 m past the doorway


def test_steering_straight_at_the_food_next_door_leads_into_the_wall():
    with Simulation(ROOMS_WORLD) as s:                                   # the start: f0 ahead, behind the wall
        run = walk(s, 80)
        assert all(r["room"] == 0 for r in run) and run[-1]["wall_contact"]
        assert abs(run[-1]["food_bearing"]) < 0.2 and run[-1]["pose"][0] < -0.2

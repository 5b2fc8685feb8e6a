"""The readings contract (dacs_bus/readings.py): the world's map as typed, named fields,
checked once per tick; a bad map is refused, naming the field."""
import dataclasses
import math

import pytest

from dacs_bus.codec import CodecError
from dacs_bus.readings import NAVIGATION, REQUIRED, Motion, Pose, Readings, ReadingsError

WIRE = {
    "force": [[4.5, 0.25], [0.0, 0.0], [3.0, -1.5], [0.5, 0.0]],
    "force_q": [[1, 0], [0, 0], [1, -1], [0, 0]],
    "pos": [[0.01, -0.02], [0.0, 0.0], [-0.01, 0.02], [0.02, 0.01]],
    "pos_q": [[1, -1], [1, 1], [-1, 1], [1, 1]],
    "belly_force": 0.0, "belly_contact": False,
    "motion": [0.012, -0.001, 0.05],
    "pose": [1.0, 2.0, 0.05, 0.01, -0.02, 1.5],
    "work": 0.21, "substance": "mud", "wall_contact": False, "cliff_ahead": True, "fallen": False,
    "faults": [[0, "h"]],
}


def test_the_world_map_as_named_fields():
    r = Readings.from_wire(WIRE)
    assert r.motion == Motion(forward=0.012, lateral=-0.001, yaw=0.05) and r.motion.forward == 0.012
    assert r.pose == Pose(1.0, 2.0, 0.05, 0.01, -0.02, 1.5) and r.pose.yaw == 1.5
    assert r.force[2] == (3.0, -1.5) and r.force_q[2] == (1, -1) and r.pos_q[0] == (1, -1)
    assert r.faults == ((0, "h"),) and r.substance == "mud" and r.cliff_ahead and not r.reset
    # the navigation readings are optional: their defaults when a world sends none
    assert (r.food_distance, r.food_bearing, r.food_eaten, r.fell, r.falls_total) == (-1.0, 0.0, 0, False, 0)
    assert Readings.from_wire(r.to_wire()) == r


def test_a_real_worlds_readings_pass_and_come_back_unchanged():
    from world import Simulation

    sim = Simulation(None, robots=("r0",), seed=0)
    try:
        for _ in range(3):
            wire = sim.step({"r0": [2, 1, 2, 1]})["r0"]
            r = Readings.from_wire(wire)
            assert Readings.from_wire(r.to_wire()) == r
            assert r.to_wire().keys() >= wire.keys()
            assert r.motion.forward == wire["motion"][0] and r.work == wire["work"]
    finally:
        sim.close()


def test_navigation_readings_and_unknown_ones():
    nav = dict(WIRE, food_bearing=-0.5, food_distance=0.8, food_eaten=1, food_eaten_total=3, fell=True,
               falls_total=2, reset=True, smell="strong")
    r = Readings.from_wire(nav)
    assert (r.food_bearing, r.food_distance, r.food_eaten, r.food_eaten_total) == (-0.5, 0.8, 1, 3)
    assert r.fell and r.falls_total == 2 and r.reset
    assert r.extra == {"smell": "strong"} and r.to_wire()["smell"] == "strong"  # a newer world's, passed on
    with pytest.raises(ReadingsError, match="non-finite"):  # if plain: the codec left it to this check
        Readings.from_wire(dict(nav, smell=[[1.0, math.nan]]))
    with pytest.raises(ReadingsError, match="unsupported value of type bytes"):
        Readings.from_wire(dict(nav, smell=b"strong"))
    assert set(NAVIGATION) <= set(r.to_wire())


@pytest.mark.parametrize("field,value,why", [
    ("motion", [0.0, 0.0], "'motion': expected [forward m, lateral m, yaw rad]"),
    ("motion", [0.0, "x", 0.0], "'motion'"),
    ("pose", [0.0] * 5, "'pose': expected [x, y, z, roll, pitch, yaw]"),
    ("force", [[1.0, 0.0]] * 3, "'force': expected 4 pairs of numbers"),
    ("force", [[1.0, math.inf]] * 4, "'force'"),
    ("force_q", [[2, 0]] * 4, "'force_q': expected 4 pairs of -1 / 0 / 1"),
    ("force_q", [[1.0, 0]] * 4, "'force_q'"),
    ("pos_q", [[0, 1]] * 4, "'pos_q': expected 4 pairs of -1 / 1"),
    ("work", math.nan, "'work': expected a finite number"),
    ("work", True, "'work'"),
    ("belly_contact", 1, "'belly_contact': expected true or false"),
    ("substance", 3, "'substance': expected a string"),
    ("faults", [[4, "h"]], "'faults': expected"),
    ("faults", [[0, "x"]], "'faults'"),
    ("food_eaten", -1, "'food_eaten': expected an integer >= 0"),
])
def test_a_bad_reading_is_refused_naming_its_field(field, value, why):
    with pytest.raises(ReadingsError, match=f"readings field {why}".replace("[", r"\[").replace("]", r"\]")):
        Readings.from_wire(dict(WIRE, **{field: value}))


def test_missing_readings_and_non_maps_are_refused():
    with pytest.raises(ReadingsError, match=r"missing field\(s\) \['motion', 'work'\]"):
        Readings.from_wire({k: v for k, v in WIRE.items() if k not in ("motion", "work")})
    with pytest.raises(ReadingsError, match="expected a map"):
        Readings.from_wire([1, 2])
    assert issubclass(ReadingsError, CodecError)  # refused like any malformed message
    assert set(REQUIRED) <= set(WIRE)


def test_tests_make_their_own_readings():
    r = Readings(motion=Motion(forward=0.01), belly_contact=True)
    assert r.motion == (0.01, 0.0, 0.0) and r.belly_contact and r.faults == () and len(r.force) == 4
    moved = dataclasses.replace(r, motion=Motion(yaw=0.1))
    assert moved.motion.yaw == 0.1 and moved.belly_contact
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.work = 1.0  # type: ignore[misc]

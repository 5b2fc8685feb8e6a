"""Food (smell, eating, respawn), fall resets and world/forage.toml (issue 16 items 2, 5)."""

import dataclasses
import json
import math

import msgpack
import pybullet as p
import pytest

from world import Simulation, WorldFileError, bundled_world, load_world_file, parse_world
from world.scripted_gaits import GAITS, HOLD_ALL
from world.sensors import NO_FOOD_DISTANCE, wrap_angle
from world.terrain import FOOD_HIDDEN_Z
from world.worldfile import Falls, Food, Ground, PhysicsParams, Plateau, RobotStart, Wall, WorldSpec

ANCHOR = load_world_file(bundled_world("flat_anchor_no_traction"))


def spec_with(food=None, robots=(RobotStart("r0", (0.0, 0.0), 0.0),), **kw) -> WorldSpec:
    return dataclasses.replace(ANCHOR, food=food, robots=robots, **kw)


def poses(run):
    return [v for r in run for v in r["pose"]]


def walk(sim, gait, ticks, robot="r0"):
    return [sim.step({robot: GAITS[gait][t % 4]})[robot] for t in range(ticks)]


# ---------------------------------------------------------------- smell

def test_no_food_reads_minus_one_and_zero_and_packs():
    with Simulation(spec_with()) as s:
        for r in (s.readings("r0"), s.step({"r0": HOLD_ALL})["r0"]):
            assert r["food_distance"] == NO_FOOD_DISTANCE == -1.0 and r["food_bearing"] == 0.0
            assert r["food_eaten"] == 0 and r["food_eaten_total"] == 0
            assert not r["fell"] and not r["reset"] and r["falls_total"] == 0
            assert msgpack.unpackb(msgpack.packb(r)) == r and json.loads(json.dumps(r)) == r
        assert s.food_items() == []


def test_smell_bearing_and_distance_for_a_known_layout():
    food = Food(items=((1.0, 0.5), (-3.0, 0.0)), respawn="never")
    robots = (RobotStart("r0", (0.0, 0.0), 0.0), RobotStart("r1", (0.0, 3.0), 90.0))
    with Simulation(spec_with(food, robots), robots=("r0", "r1")) as s:
        r0, r1 = s.readings("r0"), s.readings("r1")
        assert r0["food_distance"] == pytest.approx(math.hypot(1.0, 0.5), abs=3e-3)
        assert r0["food_bearing"] == pytest.approx(math.atan2(0.5, 1.0), abs=3e-3)  # to the left: > 0
        # r1 at (0, 3) facing +y: the nearest item is (1.0, 0.5), behind it and to its right
        assert r1["food_distance"] == pytest.approx(math.hypot(1.0, 2.5), abs=3e-3)
        assert r1["food_bearing"] == pytest.approx(wrap_angle(math.atan2(-2.5, 1.0) - math.pi / 2), abs=3e-3)
        assert -math.pi <= r1["food_bearing"] < -math.pi / 2
        # a left turn (counter-clockwise) moves the food toward the right: its bearing falls
        before = r0["food_bearing"]
        r = walk(s, "left", 8)[-1]
        assert r["pose"][5] > 0.3                                  # it turned left
        x, y, yaw = r["pose"][0], r["pose"][1], r["pose"][5]
        assert r["food_bearing"] == pytest.approx(wrap_angle(math.atan2(0.5 - y, 1.0 - x) - yaw), abs=1e-9)
        assert r["food_bearing"] < before - 0.3
        r = walk(s, "right", 16)[-1]
        assert r["pose"][5] < -0.1 and r["food_bearing"] > before   # a right turn: it rises


# ---------------------------------------------------------------- eating and respawning

FOOD = Food(items=((0.55, 0.0),), radius=0.15, respawn="random", region=(-2.0, 2.0, -2.0, 2.0),
            respawn_delay_ticks=3, clearance=0.3)


def eat_once(seed: int):
    """Walk r0 forward onto the item; return (tick it ate on, readings of the run, items after)."""
    with Simulation(spec_with(FOOD), seed=seed) as s:
        run = walk(s, "forward", 40)
        ate = [t for t, r in enumerate(run) if r["food_eaten"]]
        return ate, run, s.food_items()


def test_the_forward_trot_eats_the_food_and_it_comes_back_elsewhere():
    ate, run, items = eat_once(seed=1)
    assert len(ate) == 1 and 10 <= ate[0] <= 30
    t = ate[0]
    r = run[t]
    assert r["food_eaten"] == 1 and r["food_eaten_total"] == 1
    assert math.hypot(r["pose"][0] - 0.55, r["pose"][1]) <= FOOD.radius     # it stands on it
    assert run[t - 1]["food_distance"] > FOOD.radius - 0.03
    # gone for respawn_delay_ticks ticks: nothing to smell
    assert all(run[k]["food_distance"] == -1.0 and run[k]["food_bearing"] == 0.0 for k in range(t, t + 3))
    back = run[t + 3]
    assert back["food_distance"] > 0 and back["food_eaten_total"] == 1 and run[-1]["food_eaten_total"] == 1
    (x, y), = items
    assert -2.0 <= x <= 2.0 and -2.0 <= y <= 2.0 and (x, y) != (0.55, 0.0)
    assert back["food_distance"] > FOOD.radius + FOOD.clearance - 0.1         # not under the robot


def test_respawn_is_deterministic_for_a_seed_and_differs_for_another():
    a, b, c = eat_once(seed=1), eat_once(seed=1), eat_once(seed=2)
    assert json.dumps(a) == json.dumps(b)
    assert a[0] == c[0]                                # the physics has no random element
    assert a[2] != c[2]                                # but the spot the food comes back to has


def test_reset_restores_the_food_and_repeats_the_run():
    with Simulation(spec_with(FOOD), seed=5) as s:
        start_items, start = s.food_items(), s.readings("r0")
        first = walk(s, "forward", 40)
        items_after = s.food_items()
        assert items_after != start_items and s.tick == 40
        s.reset()
        assert s.food_items() == start_items and s.readings("r0") == start and s.tick == 0
        again = walk(s, "forward", 40)
        # with foot_contact = "anchor" a reset repeats a run closely, not bit for bit (the
        # friction reads Bullet's contact cache, which restoreState does not restore)
        assert [r["food_eaten"] for r in again] == [r["food_eaten"] for r in first]
        assert poses(again) == pytest.approx(poses(first), abs=1e-4)
        assert s.food_items() == items_after


def test_random_respawn_avoids_walls_and_cliffs():
    with Simulation(load_world_file(bundled_world("forage")), seed=3) as s:
        food, terrain = s.food, s.terrain
        x0, x1, y0, y1 = food.spec.region
        for k in range(60):
            i = k % len(food.pos)
            fx, fy = food.pos[i]
            assert food.eat([(fx, fy)], tick=100 + k)[0] >= 1
            food.respawn([], tick=100 + k + food.spec.respawn_delay_ticks)
            x, y = food.pos[i]
            assert food.present[i] and x0 <= x <= x1 and y0 <= y <= y1
            assert not terrain.blocked(x, y, food.spec.clearance)
            pos, _ = p.getBasePositionAndOrientation(food.markers[i], physicsClientId=s.client)
            assert pos[:2] == pytest.approx((x, y)) and pos[2] > -0.01           # drawn where it is


def test_same_respawn_waits_until_the_robot_steps_off_and_markers_hide():
    food = Food(items=((0.0, 0.0),), radius=0.15, respawn="same", respawn_delay_ticks=0)
    with Simulation(spec_with(food)) as s:                      # the robot starts on it
        r = s.step({"r0": HOLD_ALL})["r0"]
        assert r["food_eaten"] == 1 and s.food_items() == [None]
        marker = s.food.markers[0]
        assert p.getBasePositionAndOrientation(marker, physicsClientId=s.client)[0][2] == FOOD_HIDDEN_Z
        run = walk(s, "forward", 24)
        assert sum(x["food_eaten"] for x in run) == 0           # not eaten again while it walks off
        assert s.food_items() == [(0.0, 0.0)] and run[-1]["food_distance"] > 0.15
        assert p.getBasePositionAndOrientation(marker, physicsClientId=s.client)[0][2] > -0.01


# ---------------------------------------------------------------- falls

MESA = dict(cliffs=(Plateau(center=(0.0, 0.0), size=(1.0, 1.0), height=0.3),))


def walk_off(names=("r0",), after=5, ticks=40):
    robots = (RobotStart("r0", (0.1, 0.0), 0.0), RobotStart("r1", (0.0, 3.0), 0.0))
    spec = spec_with(robots=robots, falls=Falls(reset_after_ticks=after), **MESA)
    s = Simulation(spec, robots=names)
    start = s.readings("r0")
    return s, start, walk(s, "forward", ticks)


def test_a_robot_walked_off_the_mesa_falls_and_is_put_back_after_the_pause():
    s, start, run = walk_off()
    with s:
        fell = [t for t, r in enumerate(run) if r["fell"]]
        assert len(fell) == 1
        t = fell[0]
        assert run[t]["fallen"] and run[t]["falls_total"] == 1 and not run[t - 1]["fallen"]
        assert run[t - 1]["cliff_ahead"]                      # it was warned
        for k in range(t, t + 5):                             # lies there for 5 ticks
            assert run[k]["fallen"] and not run[k]["reset"]
        back = run[t + 5]
        assert back["reset"] and not back["fallen"] and not back["fell"] and back["falls_total"] == 1
        assert back["pose"] == start["pose"] and back["force"] == start["force"]
        assert not any(r["reset"] for r in run[t + 6:])
        # the only robot is put back as at a fresh start: a trot from there follows a fresh
        # one (with foot_contact = "anchor" closely, not bit for bit: the friction reads
        # Bullet's contact cache, which restoreState does not restore; near the mesa's edge
        # the difference grows)
        s.reset()
        r, k = s.readings("r0"), 0
        while not r["fell"]:
            r, k = s.step({"r0": GAITS["forward"][k % 4]})["r0"], k + 1
        for _ in range(5):
            r = s.step({"r0": HOLD_ALL})["r0"]
        assert r["reset"]
        later = walk(s, "forward", 8)
    with Simulation(spec_with(robots=(RobotStart("r0", (0.1, 0.0), 0.0),), **MESA)) as fresh:
        ref = walk(fresh, "forward", 8)
    assert [r["pose"][:2] for r in later] == [pytest.approx(r["pose"][:2], abs=0.02) for r in ref]


def test_with_bullet_friction_the_put_back_robot_repeats_a_fresh_run_exactly():
    spec = spec_with(robots=(RobotStart("r0", (0.1, 0.0), 0.0),), falls=Falls(reset_after_ticks=2), **MESA)
    spec = dataclasses.replace(spec, physics=PhysicsParams())
    with Simulation(spec) as s:
        run = walk(s, "forward", 60)
        t = next(t for t, r in enumerate(run) if r["reset"])
        later, frame0 = run[t + 1:], (t + 1) % 4
    with Simulation(spec) as fresh:
        ref = [fresh.step({"r0": GAITS["forward"][(frame0 + k) % 4]})["r0"] for k in range(len(later))]
    strip = ("fell", "reset", "falls_total")
    assert json.dumps([{k: v for k, v in r.items() if k not in strip} for r in later]) == \
        json.dumps([{k: v for k, v in r.items() if k not in strip} for r in ref])


def test_fall_reset_of_one_of_several_robots_and_without_falls_section():
    s, start, run = walk_off(names=("r0", "r1"), after=3)
    with s:
        t = next(t for t, r in enumerate(run) if r["fell"])
        assert run[t + 3]["reset"] and run[t + 3]["pose"][:2] == pytest.approx(start["pose"][:2], abs=1e-9)
        assert s.readings("r1")["falls_total"] == 0
    spec = spec_with(robots=(RobotStart("r0", (0.1, 0.0), 0.0),), **MESA)      # no [falls]
    with Simulation(spec) as s:
        run = walk(s, "forward", 60)
        t = next(t for t, r in enumerate(run) if r["fell"])
        assert all(r["fallen"] and not r["reset"] for r in run[t:])
        assert sum(r["fell"] for r in run) == 1 and run[-1]["falls_total"] == 1
        s.reset()
        assert s.readings("r0")["falls_total"] == 0 and not s.readings("r0")["fallen"]


def test_reset_mark_flags_the_next_tick():
    with Simulation(spec_with()) as s:
        walk(s, "forward", 4)
        s.reset("r0", mark=True)
        assert not s.readings("r0")["reset"]
        assert s.step({"r0": HOLD_ALL})["r0"]["reset"] and not s.step({"r0": HOLD_ALL})["r0"]["reset"]


# ---------------------------------------------------------------- world file

def world_error(text: str, tmp_path, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(WorldFileError) as e:
        load_world_file(path)
    return str(e.value)


@pytest.mark.parametrize("body, field, expected", [
    ("[food]\nitems = [[0, 0]]\nradius = 0\nrespawn = 'same'\n", "food.radius", "> 0.0"),
    ("[food]\nitems = [[0, 0]]\nrespawn = 'teleport'\n", "food.respawn", '"random" or "same" or "never"'),
    ("[food]\nitems = []\nrespawn = 'same'\n", "food.items", "non-empty list"),
    ("[food]\nitems = [[0, 0], [1]]\nrespawn = 'same'\n", "food.items[1]", "list of 2 numbers"),
    ("[food]\nitems = [[0, 0]]\n", "food.region", "missing"),
    ("[food]\nitems = [[0, 0]]\nregion = [1, 0, 0, 1]\n", "food.region", "xmin < xmax"),
    ("[food]\nitems = [[0, 0]]\nregion = [0, 1, 0, 0]\n", "food.region", "ymin < ymax"),
    ("[food]\nitems = [[0, 0]]\nrespawn = 'same'\nrespawn_delay_ticks = -1\n", "food.respawn_delay_ticks",
     "an integer from 0"),
    ("[food]\nitems = [[0, 0]]\nrespawn = 'same'\nsmell = 1\n", "food.smell", "unknown key"),
    ("[food]\nrespawn = 'same'\n", "food.items", "missing"),
    ("[falls]\nreset_after_ticks = 0\n", "falls.reset_after_ticks", "an integer from 1"),
    ("[falls]\nreset_after_ticks = 2.5\n", "falls.reset_after_ticks", "an integer from 1"),
    ("[falls]\nafter = 3\n", "falls.after", "unknown key"),
])
def test_bad_food_and_falls_values_name_file_and_field(tmp_path, body, field, expected):
    msg = world_error(body, tmp_path)
    assert "bad.toml" in msg and f"{field}:" in msg and expected in msg, msg


def test_food_over_no_terrain_or_without_room_stops_at_construction():
    spec = WorldSpec(ground=Ground(enabled=False), plateaus=(Plateau((0.0, 0.0), (1.0, 1.0), 0.1),),
                     food=Food(items=((3.0, 0.0),), respawn="never"), source="void.toml")
    with pytest.raises(ValueError, match=r"void.toml: food.items\[0\]: expected a position over terrain"):
        Simulation(spec)
    walled = WorldSpec(walls=(Wall((0.0, 0.0), length=2.0, thickness=2.0),), source="full.toml",
                       food=Food(items=((3.0, 0.0),), region=(-0.5, 0.5, -0.5, 0.5)))
    with pytest.raises(ValueError, match="full.toml: food.region: expected a region with room"):
        Simulation(walled, robots=("r0",))


def test_food_and_falls_parse_with_defaults():
    spec = parse_world({"food": {"items": [[1, 2]], "respawn": "same"}, "falls": {}}, source="x")
    assert spec.food == Food(items=((1.0, 2.0),), respawn="same") and spec.falls == Falls(None)
    assert WorldSpec().food is None and WorldSpec().falls.reset_after_ticks is None


# ---------------------------------------------------------------- world/forage.toml

def test_forage_world_loads_and_its_first_food_is_reachable():
    spec = load_world_file(bundled_world("forage"))
    assert 3 <= len(spec.food.items) <= 5 and spec.food.respawn == "random"
    assert spec.falls.reset_after_ticks == 50
    assert spec.physics == ANCHOR.physics
    assert len(spec.walls) >= 4 and spec.cliffs and spec.ramps
    assert any(sub.name == "mud" for sub in spec.substances)
    x0, x1, y0, y1 = spec.food.region
    assert x1 - x0 >= 5.0 and y1 - y0 >= 5.0
    with Simulation(spec) as s:
        r = s.readings("r0")
        assert 0.5 < r["food_distance"] < 2.5 and abs(r["food_bearing"]) < 0.2
        run = walk(s, "forward", 70)
        assert sum(x["food_eaten"] for x in run) == 1
        assert not any(x["fallen"] or x["wall_contact"] for x in run)


def test_forage_mesa_climbed_food_eaten_fall_and_put_back_after_50_ticks():
    spec = load_world_file(bundled_world("forage"))
    spec = dataclasses.replace(spec, robots=(RobotStart("r0", (-1.0, 1.6), 0.0),),
                               food=dataclasses.replace(spec.food, items=((1.7, 1.7),)))  # food on the mesa
    with Simulation(spec) as s:
        run = walk(s, "forward", 240)
    ate = [t for t, r in enumerate(run) if r["food_eaten"]]
    fell = [t for t, r in enumerate(run) if r["fell"]]
    reset = [t for t, r in enumerate(run) if r["reset"]]
    assert len(ate) >= 1 and run[ate[0]]["pose"][2] > 0.2            # eaten on the mesa
    assert len(fell) == 1 and fell[0] > ate[0] and reset == [fell[0] + 50]
    assert run[reset[0]]["pose"][:2] == pytest.approx([-1.0, 1.6], abs=0.01)

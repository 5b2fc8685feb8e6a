"""Simulation API: several robots, determinism, reset, input validation."""

import json

import numpy as np
import pytest

from world import ACTIONS, Simulation, WorldSpec
from world.scripted_gaits import GAITS, HOLD_ALL
from world.worldfile import RobotStart

RNG_ACTIONS = [[int(a) for a in row] for row in np.random.default_rng(7).integers(0, 5, (40, 4))]


def plan(t, i):
    """Robot i's actions at tick t: random for even i, the left turn for odd i."""
    return RNG_ACTIONS[t] if i % 2 == 0 else GAITS["left"][t % 4]


def run(sim, names, ticks=40, indices=None):
    indices = indices or list(range(len(names)))
    return [sim.step({n: plan(t, i) for n, i in zip(names, indices)}) for t in range(ticks)]


SPEC = WorldSpec(robots=(RobotStart("r0", (0.0, 0.0)), RobotStart("r1", (0.0, 2.0), 30.0),
                         RobotStart("r2", (3.0, -1.0), -90.0)))


def test_identical_runs_give_identical_readings():
    with Simulation() as a, Simulation() as b:
        assert json.dumps(run(a, ["r0"])) == json.dumps(run(b, ["r0"]))


def test_reset_repeats_a_fresh_run_exactly():
    with Simulation(SPEC, robots=("r0", "r1")) as s:
        first = run(s, ["r0", "r1"])
        s.reset()
        assert json.dumps(run(s, ["r0", "r1"])) == json.dumps(first)
        s.reset("r0")                                            # reset of one robot only
        r = s.readings("r0")
        assert r["motion"] == [0.0, 0.0, 0.0] and r["work"] == 0.0


def test_several_robots_stepped_together_match_each_robot_alone():
    names = ["r0", "r1", "r2"]
    with Simulation(SPEC, robots=tuple(names)) as s:
        together = run(s, names)
    for i, n in enumerate(names):
        with Simulation(SPEC, robots=(n,)) as s:
            alone = run(s, [n], indices=[i])
        assert json.dumps([x[n] for x in together]) == json.dumps([x[n] for x in alone]), n


def test_resetting_one_of_several_robots_leaves_the_others_alone():
    with Simulation(SPEC, robots=("r0", "r1")) as s:
        run(s, ["r0", "r1"], ticks=10)
        other = s.readings("r1")
        s.reset("r0")
        assert s.readings("r1") == other
        assert s.readings("r0")["pose"][:2] == pytest.approx([0.0, 0.0], abs=2e-3)


def test_robots_missing_from_the_step_hold():
    with Simulation(SPEC, robots=("r0", "r1")) as s:
        p1 = s.readings("r1")["pose"]
        for t in range(8):
            out = s.step({"r0": GAITS["forward"][t % 4]})
        assert set(out) == {"r0", "r1"}
        assert out["r1"]["pose"][:2] == pytest.approx(p1[:2], abs=2e-3)
        assert out["r0"]["pose"][0] > 0.1


def test_auto_placed_robots_are_apart():
    with Simulation(robots=("a", "b", "c")) as s:
        ys = [s.readings(n)["pose"][1] for n in s.robots]
        assert ys == pytest.approx([0.0, 2.0, 4.0], abs=0.01)
        for t in range(8):                                     # all walk: nobody collides
            out = s.step({n: GAITS["forward"][t % 4] for n in s.robots})
        assert all(not r["wall_contact"] and not r["belly_contact"] for r in out.values())


def test_readings_returns_a_copy():
    with Simulation() as s:
        r = s.readings("r0")
        r["pose"][0] = 99.0
        assert s.readings("r0")["pose"][0] != 99.0


@pytest.mark.parametrize("actions, word", [
    ({"nobody": [0, 0, 0, 0]}, "unknown robot 'nobody'"),
    ({"r0": [0, 0, 0]}, "length 4"),
    ({"r0": [0, 0, 0, 0, 0]}, "length 4"),
    ({"r0": [0, 0, 5, 0]}, "leg 2 out of range: 5"),
    ({"r0": [0, -1, 0, 0]}, "leg 1 out of range"),
    ({"r0": [0, 0, 1.5, 0]}, "integer"),
    ({"r0": [True, 0, 0, 0]}, "integer"),
    ({"r0": "hold"}, "list"),
    ([[0, 0, 0, 0]], "mapping"),
])
def test_step_validation(actions, word):
    with Simulation() as s:
        with pytest.raises(ValueError, match=word):
            s.step(actions)
        # a rejected step changes nothing
        assert s.readings("r0")["motion"] == [0.0, 0.0, 0.0]


def test_step_accepts_numpy_and_tuples():
    with Simulation() as s:
        s.step({"r0": np.array([0, 1, 2, 3])})
        s.step({"r0": (4, 0, 0, 0)})
        assert ACTIONS == ("hold", "v_ex", "v_rt", "h_ex", "h_rt")


@pytest.mark.parametrize("robots", [(), ("a", "a"), "r0", ("",), (1,)])
def test_constructor_validation(robots):
    with pytest.raises(ValueError):
        Simulation(robots=robots)


def test_unknown_robot_in_queries_and_closed_sim():
    s = Simulation()
    with pytest.raises(ValueError, match="unknown robot"):
        s.readings("x")
    with pytest.raises(ValueError, match="unknown robot"):
        s.reset("x")
    s.close()
    s.close()
    with pytest.raises(RuntimeError):
        s.step({"r0": HOLD_ALL})


def test_robot_over_no_terrain_is_rejected():
    from world.worldfile import Ground
    with pytest.raises(ValueError, match="over no terrain"):
        Simulation(WorldSpec(ground=Ground(enabled=False)))

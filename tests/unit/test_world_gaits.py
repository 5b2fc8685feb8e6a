"""Scripted gaits on flat ground: forward/backward displacement, turn direction, balance."""

import math

import numpy as np
import pytest

from world import Simulation, WorldSpec
from world.scripted_gaits import CARELESS, GAITS, HOLD_ALL
from world.worldfile import RobotStart

# Lower bounds per 4-frame cycle (measured on flat ground at headings 0..75 deg:
# forward 8.1..8.4 cm, backward -8.1..-8.3 cm, turns 39..44 deg per cycle).
MIN_FORWARD_M = 0.05
MIN_TURN_RAD = math.radians(10.0)


def cycles(sim, gait, n=4, robot="r0"):
    """Per-cycle [forward, lateral, yaw] sums after one start-up cycle."""
    sim.reset()
    motion = [sim.step({robot: GAITS[gait][t % 4]})[robot]["motion"] for t in range(4 * (n + 1))]
    return np.asarray(motion[4:]).reshape(-1, 4, 3).sum(axis=1)


@pytest.fixture(scope="module")
def sim():
    s = Simulation()
    yield s
    s.close()


def test_forward_moves_forward_each_cycle(sim):
    c = cycles(sim, "forward")
    assert (c[:, 0] > MIN_FORWARD_M).all(), c
    assert np.abs(c[:, 1]).max() < 0.02          # little sideways drift
    assert np.abs(c[:, 2]).max() < math.radians(5)


def test_backward_moves_backward_each_cycle(sim):
    c = cycles(sim, "backward")
    assert (c[:, 0] < -MIN_FORWARD_M).all(), c
    assert np.abs(c[:, 2]).max() < math.radians(5)


def test_left_turn_yaws_positive(sim):
    c = cycles(sim, "left")
    assert (c[:, 2] > MIN_TURN_RAD).all(), np.degrees(c[:, 2])
    assert np.abs(c[:, 0]).max() < 0.03          # turns on the spot


def test_right_turn_yaws_negative(sim):
    c = cycles(sim, "right")
    assert (c[:, 2] < -MIN_TURN_RAD).all(), np.degrees(c[:, 2])
    assert np.abs(c[:, 0]).max() < 0.03


@pytest.mark.parametrize("yaw_deg", [45.0, -120.0])
def test_gaits_work_at_other_headings(yaw_deg):
    spec = WorldSpec(robots=(RobotStart("r0", (1.0, -2.0), yaw_deg),))
    with Simulation(spec) as s:
        f = cycles(s, "forward", n=2)
        assert (f[:, 0] > MIN_FORWARD_M).all()
        lt = cycles(s, "left", n=2)
        assert (lt[:, 2] > MIN_TURN_RAD).all()
        rt = cycles(s, "right", n=2)
        assert (rt[:, 2] < -MIN_TURN_RAD).all()


def test_performed_push_frames_move_several_cm(sim):
    sim.reset()
    push = []
    for t in range(12):
        m = sim.step({"r0": GAITS["forward"][t % 4]})["r0"]["motion"]
        if t >= 4 and t % 2 == 1:                # frames 2 and 4 push the body
            push.append(m[0])
    assert min(push) > 0.02, push             # measured 4.2..4.4 cm per push frame


def test_gaits_keep_the_belly_off_the_ground(sim):
    for name, gait in GAITS.items():
        sim.reset()
        for t in range(16):
            out = sim.step({"r0": gait[t % 4]})["r0"]
            assert not out["belly_contact"], (name, t)


@pytest.mark.parametrize("name", sorted(CARELESS))
def test_careless_sequences_put_the_belly_down(sim, name):
    sim.reset()
    assert not sim.readings("r0")["belly_contact"]
    for a in CARELESS[name]:
        out = sim.step({"r0": a})["r0"]
    assert out["belly_contact"], name
    assert out["belly_force"] > 1.0


def test_lifting_one_foot_or_a_diagonal_pair_keeps_balance(sim):
    for a in ([2, 0, 0, 0], [0, 0, 0, 2], [2, 0, 2, 0], [0, 2, 0, 2]):
        sim.reset()
        out = sim.step({"r0": a})["r0"]
        out = sim.step({"r0": HOLD_ALL})["r0"]
        assert not out["belly_contact"], a


def test_holding_with_all_feet_down_does_not_drift(sim):
    sim.reset()
    p0 = sim.readings("r0")["pose"]
    for _ in range(20):
        out = sim.step({"r0": HOLD_ALL})["r0"]
        assert abs(out["motion"][0]) < 1e-3 and abs(out["motion"][1]) < 1e-3
    p1 = out["pose"]
    assert math.hypot(p1[0] - p0[0], p1[1] - p0[1]) < 2e-3
    assert abs(p1[5] - p0[5]) < math.radians(0.2)
    assert out["work"] < 0.01

"""Sensor readings: keys and types, sign conventions, quantization (Eqs. 13-14), terrain flags."""

import math

import msgpack
import numpy as np
import pybullet as p
import pytest
from hypothesis import given
from hypothesis import strategies as st

from world import (FORCE_DEADBAND_H_N, FORCE_DEADBAND_N, Simulation, WorldSpec, quantize_force,
                   quantize_position)
from world.scripted_gaits import GAITS, HOLD_ALL
from world.sensors import heading_motion, wrap_angle
from world.worldfile import Plateau, Ramp, RobotStart, Substance, Wall

KEYS = {"force", "force_q", "pos", "pos_q", "belly_force", "belly_contact", "motion", "pose",
        "work", "substance", "wall_contact", "cliff_ahead", "fallen", "faults",
        "food_bearing", "food_distance", "food_eaten", "food_eaten_total", "fell", "reset", "falls_total"}


@pytest.fixture(scope="module")
def sim():
    s = Simulation()
    yield s
    s.close()


# ---------------------------------------------------------------- quantization

def test_force_quantization_dead_band_and_signs():
    d = FORCE_DEADBAND_N
    assert quantize_force(0.0) == 0
    assert quantize_force(d) == 0 and quantize_force(-d) == 0
    assert quantize_force(d + 1e-6) == 1 and quantize_force(-d - 1e-6) == -1
    assert quantize_force(7.0) == 1 and quantize_force(-3.0) == -1
    assert quantize_force(0.9, FORCE_DEADBAND_H_N) == 0 and quantize_force(-1.1, FORCE_DEADBAND_H_N) == -1


def test_readings_quantize_with_the_documented_dead_bands(sim):
    sim.reset()
    for t in range(12):
        r = sim.step({"r0": GAITS["left"][t % 4]})["r0"]
        for (fv, fh), (qv, qh) in zip(r["force"], r["force_q"]):
            assert qv == quantize_force(fv, FORCE_DEADBAND_N)
            assert qh == quantize_force(fh, FORCE_DEADBAND_H_N)
        for (lv, lh), (qv, qh) in zip(r["pos"], r["pos_q"]):
            assert (qv, qh) == (quantize_position(lv), quantize_position(lh))


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6))
def test_force_quantization_property(f):
    q = quantize_force(f)
    assert q in (-1, 0, 1)
    assert (q == 0) == (abs(f) <= FORCE_DEADBAND_N)
    assert q == 0 or (q > 0) == (f > 0)


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1.0, max_value=1.0))
def test_position_quantization_property(l):
    q = quantize_position(l)
    assert q == (1 if l >= 0 else -1)


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-3.1, 3.1),
       st.floats(-1, 1), st.floats(-1, 1), st.floats(-3.1, 3.1))
def test_heading_motion_inverts_the_move(x0, y0, yaw0, fwd, lat, dyaw):
    x1 = x0 + fwd * math.cos(yaw0) - lat * math.sin(yaw0)
    y1 = y0 + fwd * math.sin(yaw0) + lat * math.cos(yaw0)
    m = heading_motion(x0, y0, yaw0, x1, y1, yaw0 + dyaw)
    assert m[0] == pytest.approx(fwd, abs=1e-9)
    assert m[1] == pytest.approx(lat, abs=1e-9)
    assert m[2] == pytest.approx(wrap_angle(dyaw), abs=1e-9)


def test_heading_motion_signs():
    # facing +y (yaw 90 deg): moving to -x is moving to the robot's left
    assert heading_motion(0, 0, math.pi / 2, -1, 0, math.pi / 2)[1] == pytest.approx(1.0)
    assert heading_motion(0, 0, math.pi / 2, 0, 1, math.pi / 2)[0] == pytest.approx(1.0)
    assert heading_motion(0, 0, 3.0, 0, 0, -3.0)[2] == pytest.approx(2 * math.pi - 6.0)


# ---------------------------------------------------------------- readings

def test_readings_have_exactly_the_keys_and_plain_types(sim):
    sim.reset()
    for r in (sim.readings("r0"), sim.step({"r0": GAITS["forward"][0]})["r0"]):
        assert set(r) == KEYS
        assert msgpack.unpackb(msgpack.packb(r)) == r
        assert len(r["force"]) == 4 and all(len(x) == 2 for x in r["force"])
        assert all(isinstance(v, float) for x in r["force"] + r["pos"] for v in x)
        assert all(isinstance(v, int) for x in r["force_q"] + r["pos_q"] for v in x)
        assert len(r["motion"]) == 3 and len(r["pose"]) == 6
        assert isinstance(r["belly_contact"], bool) and isinstance(r["work"], float)
        assert r["substance"] == "ground" and r["faults"] == []


def test_standing_robot_feet_carry_its_weight(sim):
    sim.reset()
    r = sim.step({"r0": HOLD_ALL})["r0"]
    fv = [f[0] for f in r["force"]]
    assert all(f > FORCE_DEADBAND_N for f in fv)
    assert sum(fv) == pytest.approx(sim.params.total_mass * 9.81, rel=0.02)
    assert r["force_q"] == [[1, 0]] * 4 or all(q[0] == 1 for q in r["force_q"])
    assert r["belly_force"] == 0.0 and not r["belly_contact"]


def test_start_pose_positions(sim):
    sim.reset()
    r = sim.readings("r0")
    half_v, half_h = sim.params.v_limit, sim.params.h_limit
    for leg, (lv, lh) in enumerate(r["pos"]):
        assert lv == pytest.approx(half_v, abs=0.002)          # all feet extended (down)
        assert abs(lh) == pytest.approx(half_h, abs=0.002)
    assert r["pos_q"] == [[1, -1], [1, 1], [1, -1], [1, 1]]    # legs 0, 2 rear; 1, 3 front


def test_lifted_foot_reads_no_force_and_retracted(sim):
    sim.reset()
    r = sim.step({"r0": [2, 0, 0, 0]})["r0"]                    # v_rt leg0
    assert r["force"][0] == [0.0, 0.0] and r["force_q"][0] == [0, 0]
    assert r["pos_q"][0][0] == -1 and r["pos"][0][0] < -0.015
    r = sim.step({"r0": [3, 0, 0, 0]})["r0"]                    # h_ex in the air
    assert r["pos_q"][0] == [-1, 1]
    r = sim.step({"r0": [1, 0, 0, 0]})["r0"]                    # v_ex: down again
    assert r["pos_q"][0] == [1, 1] and r["force_q"][0][0] == 1


def test_motion_is_in_the_heading_frame():
    spec = WorldSpec(robots=(RobotStart("r0", (0.0, 0.0), 90.0),))   # facing +y
    with Simulation(spec) as s:
        total = np.zeros(3)
        for t in range(8):
            total += s.step({"r0": GAITS["forward"][t % 4]})["r0"]["motion"]
        pose = s.readings("r0")["pose"]
        assert total[0] > 0.1 and abs(total[1]) < 0.03
        assert pose[1] > 0.1 and abs(pose[0]) < 0.05
        assert pose[5] == pytest.approx(math.pi / 2, abs=0.1)


@pytest.mark.parametrize("yaw_deg, sign", [(0.0, 1), (180.0, -1)])
def test_horizontal_force_sign_on_a_slope(yaw_deg, sign):
    """On a 12 deg ramp the ground's friction holds the robot up-slope: f_h > 0 facing uphill."""
    slope = math.radians(12.0)
    spec = WorldSpec(ramps=(Ramp(center=(0.0, 0.0), length=2.0, width=2.0, slope_deg=12.0),),
                     robots=(RobotStart("r0", (0.0, 0.0), yaw_deg),))
    with Simulation(spec) as s:
        for _ in range(3):
            r = s.step({"r0": HOLD_ALL})["r0"]
        weight = s.params.total_mass * 9.81
        fv = sum(f[0] for f in r["force"])
        fh = sum(f[1] for f in r["force"])
        assert fv == pytest.approx(weight * math.cos(slope), rel=0.1)
        assert sign * fh == pytest.approx(weight * math.sin(slope), rel=0.2)
        assert abs(r["motion"][0]) < 1e-3                      # it holds on the slope


def test_belly_force_when_lying_on_the_ground(sim):
    sim.reset()
    r = sim.step({"r0": [2, 2, 2, 2]})["r0"]
    assert r["belly_contact"]
    assert r["belly_force"] == pytest.approx(sim.params.total_mass * 9.81, rel=0.05)
    assert all(q[0] == 0 for q in r["force_q"])
    r = sim.step({"r0": [1, 1, 1, 1]})["r0"]                  # stand up again
    assert not r["belly_contact"] and r["work"] > 0.3


def test_work_is_small_for_air_moves_and_large_for_loaded_moves(sim):
    sim.reset()
    sim.step({"r0": [2, 0, 0, 0]})
    air = sim.step({"r0": [3, 0, 0, 0]})["r0"]["work"]        # swing a lifted leg
    sim.reset()
    loaded = sim.step({"r0": [3, 4, 3, 4]})["r0"]["work"]     # drag a loaded diagonal pair
    assert air < 0.1 < loaded
    from world import DIFFICULT_WORK_J
    assert air < DIFFICULT_WORK_J < loaded


# ---------------------------------------------------------------- terrain flags

def test_cliff_ahead_on_a_mesa_edge_and_fallen_after_a_drop():
    spec = WorldSpec(cliffs=(Plateau(center=(0.0, 0.0), size=(1.0, 1.0), height=0.5),),
                     robots=(RobotStart("r0", (0.25, 0.0), 0.0), RobotStart("r1", (-0.25, 3.0), 0.0)))
    # r0 faces the mesa's edge 0.25 m ahead; r1 stands on the flat ground
    with Simulation(spec, robots=("r0", "r1")) as s:
        r0, r1 = s.readings("r0"), s.readings("r1")
        assert r0["cliff_ahead"] and not r0["fallen"] and r0["pose"][2] > 0.5
        assert not r1["cliff_ahead"] and not r1["fallen"]
        # push the robot off the mesa (teleport 0.8 m forward, in the air) and let it drop
        b = s.body_id("r0")
        pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=s.client)
        p.resetBasePositionAndOrientation(b, [pos[0] + 0.8, pos[1], pos[2]], orn, physicsClientId=s.client)
        for _ in range(3):
            r0 = s.step({})["r0"]
        assert r0["fallen"] and r0["pose"][2] < 0.2
        r0 = s.step({})["r0"]
        assert r0["fallen"]                                     # latched
        s.reset("r0")
        assert not s.readings("r0")["fallen"] and s.readings("r0")["pose"][2] > 0.5


def test_stepping_down_a_low_step_is_not_a_fall():
    spec = WorldSpec(plateaus=(Plateau(center=(0.0, 0.0), size=(0.6, 1.0), height=0.03),),
                     robots=(RobotStart("r0", (0.0, 0.0), 0.0),))
    with Simulation(spec) as s:
        for t in range(40):
            r = s.step({"r0": GAITS["forward"][t % 4]})["r0"]
            assert not r["fallen"] and not r["cliff_ahead"]
        assert r["pose"][0] > 0.4 and r["pose"][2] < 0.06       # it walked off the step


def test_fallen_below_the_floor_without_ground():
    spec = WorldSpec(ground=__import__("world").worldfile.Ground(enabled=False), floor_z=-0.5,
                     plateaus=(Plateau(center=(0.0, 0.0), size=(1.0, 1.0), height=0.1),))
    with Simulation(spec) as s:
        assert not s.readings("r0")["fallen"]
        b = s.body_id("r0")
        pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=s.client)
        p.resetBasePositionAndOrientation(b, [2.0, 0.0, pos[2]], orn, physicsClientId=s.client)
        fallen = [s.step({})["r0"]["fallen"] for _ in range(5)]
        assert fallen[-1]


def test_wall_contact():
    spec = WorldSpec(walls=(Wall(center=(0.5, 0.0), length=2.0, yaw_deg=90.0),))
    with Simulation(spec) as s:
        assert not s.readings("r0")["wall_contact"]
        hits = [s.step({"r0": GAITS["forward"][t % 4]})["r0"]["wall_contact"] for t in range(24)]
        assert any(hits)


def test_substances_name_friction_and_drag():
    def walk(name, friction, drag):
        spec = WorldSpec(substances=(Substance(name=name, center=(0.0, 0.0), size=(4.0, 4.0),
                                               friction=friction, drag=drag),))
        with Simulation(spec) as s:
            assert s.readings("r0")["substance"] == name
            x0 = s.readings("r0")["pose"][0]
            for t in range(16):
                r = s.step({"r0": GAITS["forward"][t % 4]})["r0"]
            return r["pose"][0] - x0
    ground = walk("food", 1.0, 0.0)
    ice = walk("ice", 0.05, 0.0)
    mud = walk("mud", 1.5, 40.0)
    assert ground > 0.25
    assert ice < 0.6 * ground
    assert mud < 0.9 * ground

"""Actuator faults (paper Sec. IV malfunction): a disabled actuator is a free joint."""

import numpy as np
import pybullet as p
import pytest

from world import Simulation
from world.robot import h_joint
from world.scripted_gaits import GAITS, HOLD_ALL


def forward_per_cycle(sim, n=4):
    sim.reset()
    m = [sim.step({"r0": GAITS["forward"][t % 4]})["r0"]["motion"][0] for t in range(4 * (n + 1))]
    return float(np.mean(np.asarray(m[4:]).reshape(-1, 4).sum(axis=1)))


@pytest.fixture()
def sim():
    s = Simulation()
    yield s
    s.close()


def test_disabled_horizontal_actuator_exerts_no_horizontal_force(sim):
    sim.set_fault("r0", 0, "h", True)
    body = sim.body_id("r0")
    before = sim.readings("r0")
    assert before["faults"] == [[0, "h"]]
    for a in (3, 4, 3):                                         # h_ex, h_rt, h_ex on leg0
        r = sim.step({"r0": [a, 0, 0, 0]})["r0"]
        assert abs(r["motion"][0]) < 1e-3 and abs(r["motion"][2]) < 1e-3
        assert r["pos"][0][1] == pytest.approx(before["pos"][0][1], abs=1e-3)   # foot did not move
        assert abs(r["force"][0][1]) < 0.5                       # no horizontal foot force
        assert r["force_q"][0][0] == 1                          # still bears vertical load
        motor = p.getJointState(body, h_joint(0), physicsClientId=sim.client)[3]
        assert abs(motor) < 0.15  # 0.5% of the 30 N limit: it reads 0.095 N (cone: 0.026), constant
        assert r["work"] < 0.01


def test_crippled_leg_slows_the_forward_gait_and_restoring_repairs_it(sim):
    intact = forward_per_cycle(sim)
    sim.set_fault("r0", 3, "h", True)
    crippled = forward_per_cycle(sim)
    assert crippled < 0.85 * intact, (crippled, intact)         # measured 6.5 vs 8.2 cm
    assert crippled > 0.0                                       # a limping gait still moves
    sim.set_fault("r0", 3, "h", False)
    assert sim.readings("r0")["faults"] == []
    assert forward_per_cycle(sim) == pytest.approx(intact, rel=0.1)


def test_disabled_vertical_actuator_collapses_under_load_and_hangs_in_the_air(sim):
    # with all four feet down, three legs carry the body and leg0's limp joint stays put
    sim.step({"r0": [0, 2, 0, 2]})                               # stand on the pair 0, 2
    sim.set_fault("r0", 0, "v", True)
    r = sim.step({"r0": [1, 0, 0, 0]})["r0"]                    # v_ex ignored
    assert r["pos_q"][0][0] == -1                               # pushed up to the retracted end
    assert r["belly_contact"]                                   # the body sinks onto its belly
    assert r["faults"] == [[0, "v"]]
    sim.set_fault("r0", 0, "v", False)
    sim.reset()
    sim.step({"r0": [2, 0, 0, 0]})                               # lift leg0 (3 legs carry)
    sim.set_fault("r0", 0, "v", True)
    r = sim.step({"r0": HOLD_ALL})["r0"]
    assert r["pos"][0][0] > 0.0                                  # it drops toward extended
    assert not r["belly_contact"]


def test_fault_commands_are_ignored_and_restorable(sim):
    sim.set_fault("r0", 2, "h", True)
    sim.set_fault("r0", 2, "v", True)
    assert sim.readings("r0")["faults"] == [[2, "h"], [2, "v"]]
    sim.set_fault("r0", 2, "h", True)                           # idempotent
    assert len(sim.readings("r0")["faults"]) == 2
    sim.set_fault("r0", 2, "v", False)
    sim.set_fault("r0", 2, "h", False)
    assert sim.readings("r0")["faults"] == []
    sim.reset()
    sim.step({"r0": [0, 0, 2, 0]})
    r = sim.step({"r0": [0, 0, 3, 0]})["r0"]                    # leg2 works again
    assert r["pos_q"][2] == [-1, 1]


def test_faults_persist_across_reset(sim):
    sim.set_fault("r0", 1, "h", True)
    sim.reset()
    assert sim.readings("r0")["faults"] == [[1, "h"]]
    r = sim.step({"r0": [0, 4, 0, 0]})["r0"]
    assert r["pos_q"][1][1] == 1                                # h_rt ignored: still front


@pytest.mark.parametrize("args, word", [
    (("rX", 0, "h", True), "unknown robot"),
    (("r0", 4, "h", True), "leg"),
    (("r0", True, "h", True), "leg"),
    (("r0", 0, "x", True), "direction"),
    (("r0", 0, "h", 1), "bool"),
])
def test_set_fault_validation(sim, args, word):
    with pytest.raises(ValueError, match=word):
        sim.set_fault(*args)


@pytest.mark.parametrize("contact", ["bullet", "anchor"])
def test_no_traction_fault_takes_the_feet_friction_until_restored(contact):
    """``h_fault = "no_traction"``: the disabled actuator's foot still bears load but
    passes no horizontal force, end stops or not (the default "free" one does: they hold)."""
    from world.worldfile import PhysicsParams, WorldSpec

    def leg0_horizontal(h_fault):
        s = Simulation(WorldSpec(physics=PhysicsParams(foot_contact=contact, h_fault=h_fault)))
        try:
            intact = forward_per_cycle(s)
            s.set_fault("r0", 0, "h", True)
            s.reset()
            f, loaded = [], 0
            for t in range(40):
                r = s.step({"r0": GAITS["forward"][t % 4]})["r0"]
                f.append(abs(r["force"][0][1]))
                loaded += r["force_q"][0][0] == 1
            s.set_fault("r0", 0, "h", False)
            return max(f), loaded, intact, forward_per_cycle(s)
        finally:
            s.close()

    f_nt, loaded, intact, restored = leg0_horizontal("no_traction")
    f_free = leg0_horizontal("free")[0]
    assert f_nt < 0.5 and loaded >= 10, (f_nt, loaded)   # measured 0.19 N (anchor), 0.16 (Bullet); 20 of 40
    assert restored == pytest.approx(intact, rel=0.1)      # the friction comes back with the actuator
    if contact == "anchor":                                # our sensor reads the friction: the free
        assert f_free > 2.0, f_free                         # carriage's foot pushes via its end stops (6 N)

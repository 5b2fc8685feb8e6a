"""The anchor model in C (world/_anchor.c) gives the world the same numbers as the
Python model (world/foot_friction.py), bit for bit: on level ground, on a ramp
(a tilted contact plane), in mud (friction gains), with an actuator failing mid-run
and after a reset."""
from __future__ import annotations

import pytest

from world import Simulation, anchor_c, load_world_file
from world.scripted_gaits import GAITS

WORLD = """
description = "anchor model check: r0 on a ramp, r1 in mud"
robot_spacing = 2.0
[ground]
enabled = true
friction = 1.0
[physics]
timestep = 0.01
substeps = 20
solver_iterations = 10
settle_substeps = 60
gravity = 9.81
cone_friction = false
foot_contact = "anchor"
h_fault = "no_traction"
[[ramps]]
center = [0.0, 0.0]
length = 2.0
width = 2.0
slope_deg = 8.0
yaw_deg = 30.0
[[substances]]
name = "mud"
center = [0.0, 3.0]
size = [2.0, 2.0]
[[robots]]
name = "r0"
position = [0.0, 0.0]
yaw_deg = 10.0
[[robots]]
name = "r1"
position = [0.0, 3.0]
yaw_deg = -20.0
"""

ORDER = ("forward", "left", "backward", "right")


def _run(spec, enabled: bool, ticks: int) -> list:
    anchor_c.ENABLED = enabled
    try:
        sim = Simulation(spec, robots=("r0", "r1"), seed=1)
    finally:
        anchor_c.ENABLED = True
    try:
        assert (sim._anchor_c is not None) == enabled
        out = []
        for t in range(ticks):
            if t == ticks // 3:
                sim.set_fault("r0", 0, "h", True)
            if t == ticks // 2:
                sim.reset("r1")
            g = GAITS[ORDER[(t // 40) % 4]]
            out.append(sim.step({"r0": g[t % len(g)], "r1": g[(t + 2) % len(g)]}))
        return out
    finally:
        sim.close()


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("w") / "check.toml"
    path.write_text(WORLD)
    return load_world_file(path)


def test_the_c_model_runs_here(spec):
    """Bound to this PyBullet client, and the feet it keeps are the ones standing: after a
    tick on the ground every foot of both robots has an anchor in the C state."""
    import pybullet

    with Simulation(spec, robots=("r0", "r1"), seed=1) as sim:
        assert sim._anchor_c is not None, "world/_anchor.c was not built or could not bind to PyBullet"
        assert sim._anchor_c.num_bodies() == pybullet.getNumBodies(physicsClientId=sim.client)
        sim.step({"r0": [0, 0, 0, 0], "r1": [0, 0, 0, 0]})
        assert len(sim._c_feet) == 2
        for feet in sim._c_feet:
            anchors, _ = feet.state()
            assert len(anchors) == 4 and all(a is not None for a in anchors), anchors


def test_the_c_model_gives_the_python_models_readings_bit_for_bit(spec):
    py = _run(spec, False, 160)
    c = _run(spec, True, 160)
    for t, (a, b) in enumerate(zip(py, c)):
        assert a == b, f"tick {t}: the readings differ"
    # the run exercised what it is meant to: a tilted contact plane, mud, a fault
    assert any(abs(r["r0"]["pose"][4]) > 0.05 for r in py), "r0 never stood tilted on the ramp"
    assert any(r["r1"]["substance"] == "mud" for r in py)


def test_elf_symbol_finds_the_client_table():
    import os

    import pybullet

    off = anchor_c.elf_symbol(os.path.realpath(pybullet.__file__), anchor_c.TABLE_SYMBOL)
    assert off is not None and off > 0
    assert anchor_c.elf_symbol(os.path.realpath(pybullet.__file__), b"no_such_symbol_here") is None

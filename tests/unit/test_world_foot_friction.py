"""The anchor model of foot friction (world/foot_friction.py), pure, and in the world."""
import math

import pytest

from world.foot_friction import AnchorFriction, FootContact


def contact(pos, vel=(0.0, 0.0, 0.0), yaw=0.0, force=4.0, mu=0.5, lateral=0.1):
    return FootContact(normal=(0.0, 0.0, 1.0), force=force, mu_x=mu, mu_y=mu * lateral, position=pos,
                       velocity=vel, forward=(math.cos(yaw), math.sin(yaw), 0.0))


def test_a_sticking_foot_is_pulled_back_to_where_it_touched_down():
    f = AnchorFriction(1, k=2000.0, d=30.0)
    assert f.forces([contact((1.0, 2.0, 0.0))]) == [(0.0, 0.0, 0.0)]        # anchored here
    (fx, fy, fz), = f.forces([contact((1.0005, 2.0, 0.0), vel=(0.01, 0.0, 0.0))])
    assert fx == pytest.approx(-2000 * 0.0005 - 30 * 0.01) and fy == fz == 0.0
    assert f.forces([None]) == [None] and f.anchors == [None]               # lifted: anchor dropped


def test_a_sliding_foot_is_held_at_the_bound_of_its_own_axis_and_its_anchor_follows():
    f = AnchorFriction(1)
    f.forces([contact((0.0, 0.0, 0.0))])
    (fx, fy, _), = f.forces([contact((0.0, 0.05, 0.0), vel=(0.0, 0.2, 0.0))])   # across: 0.05 * 4 N
    assert fx == pytest.approx(0.0) and fy == pytest.approx(-0.2)
    (fx, fy, _), = f.forces([contact((0.0, 0.05, 0.0))])                 # stopped: it sticks, the
    assert fy == pytest.approx(-0.2)                                       # spring pulling at the bound
    (fx, _, _), = f.forces([contact((0.05, 0.05, 0.0), vel=(0.2, 0.0, 0.0))])
    assert fx == pytest.approx(-2.0)                                       # along: 0.5 * 4 N


@pytest.mark.parametrize("yaw", [0.3, 1.0, 2.5])
def test_the_same_at_every_heading(yaw):
    def rot(v, a):
        return (v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a), v[2])
    moves = [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.001, 0.003, 0.0), (0.02, 0.3, 0.0)),
             ((0.004, 0.02, 0.0), (0.05, 0.1, 0.0)), ((0.0045, 0.021, 0.0), (0.0, 0.0, 0.0))]
    a, b = AnchorFriction(1), AnchorFriction(1)
    for pos, vel in moves:
        (fa,) = a.forces([contact(pos, vel)])
        (fb,) = b.forces([contact(rot(pos, yaw), rot(vel, yaw), yaw=yaw)])
        assert fb == pytest.approx(rot(fa, yaw), abs=1e-9)


def test_in_the_world_the_scripted_turns_make_the_same_turns_at_every_heading():
    import dataclasses

    from world import Simulation, WorldSpec
    from world.scripted_gaits import GAITS
    from world.worldfile import RobotStart

    spec = WorldSpec()
    spec = dataclasses.replace(spec, physics=dataclasses.replace(spec.physics, foot_contact="anchor"))
    runs = []
    for h in (0.0, 20.0, 45.0, 70.0):
        with Simulation(dataclasses.replace(spec, robots=(RobotStart("r0", (0.0, 0.0), h),))) as sim:
            yaw = [sim.step({"r0": GAITS["left"][t % 4]})["r0"]["motion"][2] for t in range(24)]
        runs.append([math.degrees(sum(yaw[i:i + 4])) for i in range(8, 24, 4)])
    # cycle by cycle the same turn at every heading (Bullet's pyramid: 36-49 degrees a cycle
    # by heading); measured 34.5-37.8 degrees a cycle
    for other in runs[1:]:
        assert other == pytest.approx(runs[0], abs=0.05), runs
    assert min(runs[0]) > 25.0, runs

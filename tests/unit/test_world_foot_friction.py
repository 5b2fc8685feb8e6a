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


def _reference(anchors, contacts, k=2000.0, d=30.0):
    """The model as first written (one foot at a time, vectors as tuples): what
    AnchorFriction.step must reproduce bit for bit."""
    def dot(a, b):
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    out = []
    for i, c in enumerate(contacts):
        if c is None or c.force <= 0.0:
            anchors[i] = None
            out.append(None)
            continue
        ln = math.sqrt(dot(c.normal, c.normal))
        n = (c.normal[0] / ln, c.normal[1] / ln, c.normal[2] / ln)
        fn = dot(c.forward, n)
        t1 = (c.forward[0] - fn * n[0], c.forward[1] - fn * n[1], c.forward[2] - fn * n[2])
        lt = math.sqrt(dot(t1, t1))
        if lt < 1e-9:
            anchors[i] = None
            out.append(None)
            continue
        t1 = (t1[0] / lt, t1[1] / lt, t1[2] / lt)
        t2 = (n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0])
        pos = c.position
        a = anchors[i] if anchors[i] is not None else pos
        disp = (pos[0] - a[0], pos[1] - a[1], pos[2] - a[2])
        dl = [dot(disp, t1), dot(disp, t2)]
        vl = (dot(c.velocity, t1), dot(c.velocity, t2))
        f = [0.0, 0.0]
        for j, cap in enumerate((c.mu_x * c.force, c.mu_y * c.force)):
            fj = -k * dl[j] - d * vl[j]
            if abs(fj) > cap:
                fj = math.copysign(cap, fj)
                dl[j] = -fj / k
            f[j] = fj
        anchors[i] = tuple(pos[m] - dl[0] * t1[m] - dl[1] * t2[m] for m in range(3))
        out.append(tuple(f[0] * t1[m] + f[1] * t2[m] for m in range(3)))
    return out


@pytest.mark.parametrize("level", [True, False])
def test_the_fast_path_gives_the_reference_numbers_bit_for_bit(level):
    """step() (what the world calls: level ground's frame once for all feet, the zero
    terms left out) and forces() against the model as first written, over random
    contacts: sticking, sliding, lifting, tilted planes."""
    import random
    rng = random.Random(3)
    fast, records, ref_anchors = AnchorFriction(4), AnchorFriction(4), [None] * 4
    for _ in range(300):
        yaw, pitch = rng.uniform(-math.pi, math.pi), rng.uniform(-0.2, 0.2)
        fwd = (math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), math.sin(pitch))
        contacts = []
        for _foot in range(4):
            if rng.random() < 0.25:
                contacts.append(None)
                continue
            n_force = rng.uniform(0.1, 8.0)
            normal = (0.0, 0.0, n_force) if level else \
                (rng.uniform(-0.3, 0.3) * n_force, rng.uniform(-0.3, 0.3) * n_force, n_force)
            pos = tuple(rng.uniform(-0.01, 0.01) for _ in range(3))
            vel = tuple(rng.uniform(-0.1, 0.1) for _ in range(3))
            mu = rng.uniform(0.0, 0.6)
            contacts.append(FootContact(normal=normal, force=n_force, mu_x=mu, mu_y=0.1 * mu, position=pos,
                                        velocity=vel, forward=fwd))
        want = _reference(ref_anchors, contacts)
        got = fast.step([(i, *c.normal, c.force, c.mu_x, c.mu_y, c.position, c.velocity)
                         for i, c in enumerate(contacts) if c is not None], fwd)
        assert got == want and fast.anchors == ref_anchors
        assert records.forces(contacts) == want and records.anchors == ref_anchors


def test_in_the_main_job_world_the_same_run_twice_is_bit_identical():
    from world import Simulation, bundled_world, load_world_file
    from world.scripted_gaits import GAITS

    runs = []
    for _ in range(2):
        with Simulation(load_world_file(bundled_world("flat_anchor_no_traction")), robots=("r0", "r1")) as sim:
            rows = []
            for t in range(16):
                if t == 8:
                    sim.set_fault("r0", 2, "h", True)
                out = sim.step({"r0": GAITS["left"][t % 4], "r1": GAITS["forward"][t % 4]})
                rows.append([out[r]["pose"] + [x for f in out[r]["force"] for x in f] for r in out])
        runs.append(rows)
    assert runs[0] == runs[1]

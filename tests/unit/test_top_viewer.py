"""``dacs view``'s geometry and what it logs (deploy/tools/viewer.py), and its feed."""
from __future__ import annotations

import math
from collections import Counter

import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dacs_bus.readings import Readings
from deploy.tools import viewer
from deploy.commands.view import Feed
from deploy.tools.viewer import feet, food_items, nearest_food, quaternion

angle = st.floats(-math.pi, math.pi)


@settings(max_examples=50, deadline=None)
@given(angle, st.floats(-1.4, 1.4), angle)
def test_quaternion_is_pybullets(roll, pitch, yaw):
    q = quaternion(roll, pitch, yaw)
    ref = p.getQuaternionFromEuler((roll, pitch, yaw))
    sign = 1 if sum(a * b for a, b in zip(q, ref)) >= 0 else -1  # q and -q are one rotation
    assert all(math.isclose(a, sign * b, abs_tol=1e-9) for a, b in zip(q, ref))
    back = p.getEulerFromQuaternion(q)
    assert all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(back, (roll, pitch, yaw)))


def test_geometry_is_the_robots():
    from world.robot import LEG_SIGNS, QuadrupedParams

    q = QuadrupedParams()
    assert viewer.BODY_HALF == q.body_half_extents and viewer.HIP == (q.hip_x, q.hip_y)
    assert (viewer.V_STROKE, viewer.CLEARANCE, viewer.FOOT_HALF) == (q.v_stroke, q.clearance, q.foot_half_extents)
    assert viewer.LEG_SIGNS == LEG_SIGNS


def test_feet_in_the_body_frame():
    lim = viewer.V_STROKE / 2
    down = feet([(lim, 0.0)] * 4)  # all extended, centred: the soles `clearance` below the belly
    belly = -viewer.BODY_HALF[2]
    for (x, y, z), (sx, sy) in zip(down, viewer.LEG_SIGNS):
        assert (x, y) == pytest.approx((sx * viewer.HIP[0], sy * viewer.HIP[1]))
        assert z - viewer.FOOT_HALF[2] == pytest.approx(belly - viewer.CLEARANCE)
    up = feet([(-lim, 0.02)] * 4)  # retracted: a sole 0.5 cm above the belly plane (world/robot.py)
    assert up[0][2] - viewer.FOOT_HALF[2] == pytest.approx(belly + 0.005)
    assert up[0][0] == pytest.approx(viewer.HIP[0] + 0.02)


def test_food_places():
    assert nearest_food(1.0, 2.0, 0.0, 0.0, -1.0) is None
    assert nearest_food(1.0, 2.0, math.pi / 2, 0.0, 0.5) == pytest.approx((1.0, 2.5))
    assert nearest_food(0.0, 0.0, 0.0, -math.pi / 2, 2.0) == pytest.approx((0.0, -2.0))
    assert food_items(0, 0, 0, ()) == []
    places = food_items(1.0, 0.0, math.pi, ((0.0, 1.0, True), (math.pi / 2, 2.0, False)))
    assert places == [pytest.approx((0.0, 0.0))]


def test_feed_drops_the_oldest_when_full_and_knows_when_the_run_is_over():
    now = [0.0]
    f = Feed(maxlen=3, gone_s=15.0, clock=lambda: now[0])
    for i in range(5):
        f.put("k", bytes([i]))
    assert [d for _, d in f.q] == [b"\x02", b"\x03", b"\x04"] and f.dropped == 2
    assert not f.over  # no world seen yet
    f.world("dacs/_world/world/alive", True)
    f.world("dacs/_world/world/alive", False)  # gone: restarting, or over
    now[0] = 10.0
    assert not f.over
    f.world("dacs/_world/world/alive", True)  # restarted
    now[0] = 30.0
    assert not f.over
    f.world("dacs/_world/world/alive", False)
    now[0] = 45.0
    assert f.over  # gone 15 s
    g = Feed()
    g.world_done()
    assert g.over


def test_rerun_log_writes_the_entities(tmp_path):
    rr = pytest.importorskip("rerun")
    chunk = pytest.importorskip("rerun.chunk")
    path = tmp_path / "t.rrd"
    rec = rr.RecordingStream("dacs_test")
    rec.save(path)
    now = [0.0]
    log = viewer.RerunLog(rr, rec, clock=lambda: now[0])
    base = Readings(food_distance=1.0, food_bearing=0.5).to_wire()
    places = ((1.0, 0.0), (0.0, 2.0))  # two food items; the second eaten at tick 12

    def smell(x, yaw, t):
        return [[math.atan2(fy, fx - x) - yaw, math.hypot(fx - x, fy), i == 0 or t < 12]
                for i, (fx, fy) in enumerate(places)]

    for t in range(25):
        x, yaw = 0.01 * t, 0.1 * t
        r = dict(base, pose=[x, 0.0, 0.05, 0.0, 0.0, yaw], faults=[[0, "h"]] if t >= 20 else [],
                 food_eaten_total=1 if t >= 12 else 0, food_items=smell(x, yaw, t))
        r["food_bearing"], r["food_distance"] = r["food_items"][0][:2]  # the first is the nearest
        if t >= 15:
            r["food_distance"] = -1.0
        log.sense("r0", t, r)
        now[0] += 0.01
        log.telemetry("r0", "locomotion", t, {"progress": f"fwd {10 - 0.1 * (t // 5):.1f} back -"},
                      names=("forward", "backward"))
    log.telemetry("r0", "hunger", 30, {"eaten_total": 1, "food_distance": 1.2})
    log.telemetry("r0", "hunger", 40, {"eaten_total": 1, "food_distance": 1.0})  # unchanged: not logged again
    assert now[0] - 0 == log.pending_s() and log.robots["r0"]["ticks"] == list(range(25))  # buffered
    log.flush()
    assert log.pending_s() == 0.0 and log.robots["r0"]["ticks"] == []
    rec.flush()
    rec.disconnect()
    rows = Counter()
    texts, items = [], []
    for c in chunk.RrdReader(path).stream():
        rows[c.entity_path] += c.num_rows
        if c.entity_path == "/log/r0":
            texts += [x[0] for x in c.to_record_batch().column("TextLog:text").to_pylist()]
        if c.entity_path == "/world/food/items":
            items += c.to_record_batch().column("Points3D:positions").to_pylist()
    assert rows["/world/r0"] == 25 and rows["/world/r0/feet"] == 1 + 25 and rows["/world/r0/body"] == 1  # + static
    assert rows["/world/paths/r0"] == 1  # at tick 20 (one point at tick 0 is no line)
    assert rows["/world/food/r0"] == 2  # the nearest item where the smell puts it, then a Clear at tick 15
    assert rows["/world/food/items"] == 2  # two items, then one after tick 12
    assert [[pytest.approx([x, y, 0.02], abs=1e-5) for x, y in ps] for ps in (places, places[:1])] == items
    assert rows["/curves/r0/locomotion/cost/forward"] == 5 and "/curves/r0/locomotion/cost/backward" not in rows
    assert rows["/curves/r0/hunger/eaten_total"] == 1
    assert texts == ["ate (eaten 1)", "failed: leg0 horizontal"]


@pytest.mark.parametrize("argv, says", [
    ([], "expected --spawn"),
    (["--save", "run.mcap"], "expected a path ending in .rrd"),
    (["--save", "/nonexistent-folder/run.rrd"], "expected a path in an existing folder"),
    (["--spawn"], "--spawn needs a display"),
])
def test_view_refuses_bad_arguments_before_connecting(argv, says, monkeypatch):
    from deploy.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)

    with pytest.raises(SystemExit) as e:
        main(["view", *argv, "--connect", "tcp/127.0.0.1:1"])
    assert says in str(e.value)

"""The locomotion level's pure parts, the gait drive's judge, step costs and convergence."""
import math

import pytest

from dacs_bus.plugin import Judgement, LevelInputs
from services.abm.actions import decode_action
from services.abm.costs import StepCounter, converged_at
from services.levels.gait_drive import GaitDriveLevel
from services.levels.locomotion import LocomotionLevel, effective_actions, quantized_state

FWD, BACK, LEFT, RIGHT = range(4)


def sense(dx=0.0, dyaw=0.0, belly=False, work=0.1):
    return {"motion": [dx, 0.0, dyaw], "belly_contact": belly, "work": work,
            "force_q": [[1, 0], [0, 1], [1, -1], [0, 0]], "pos_q": [[1, 1], [-1, 1], [1, -1], [-1, -1]],
            "force": [[1.0, 0.0]] * 4, "pos": [[0.01, 0.01]] * 4}


def drive_step(d, t, **kw):
    return d.step(LevelInputs(tick=t, phase=0, sense=sense(**kw)))


def test_drive_judges_net_progress_not_rocking():
    d = GaitDriveLevel({"period_ticks": 1000}, 0)
    out = drive_step(d, 0)
    assert out.action == FWD and out.r_g_below == 0.0 and not out.performed_below
    # rocking 4 cm forward and back earns one step, then nothing (Eq. 15: r_g = -R_g)
    got = [drive_step(d, t, dx=0.04 if t % 2 else -0.04).performed_below for t in range(1, 9)]
    assert got == [True] + [False] * 7
    # the rocking left a 4 cm debt; then real progress of 1.6 cm a tick makes a step every second tick
    got = [drive_step(d, t, dx=0.016) for t in range(9, 17)]
    assert [o.performed_below for o in got] == [False, False, False, True, False, True, False, True], got
    assert all(o.r_g_below == (0.0 if o.performed_below else -1.0) for o in got)


def test_drive_debt_floor_lets_wide_swings_earn_steps():
    # swinging 12 degrees right and back left nets nothing; with the debt held at
    # 2 minimums (5.7 degrees) every swing back counts as a right-turn step
    swings = [-0.21 if t % 2 else 0.21 for t in range(1, 13)]
    for debt, steps in ((2.0, 6), (None, 1)):
        d = GaitDriveLevel({"period_ticks": 1000, "debt_steps": debt}, 0)
        drive_step(d, 0)
        got = [drive_step(d, t, dyaw=y).verdicts_below[RIGHT] for t, y in enumerate(swings, start=1)]
        assert sum(got) == steps, (debt, got)
    with pytest.raises(ValueError, match="debt_steps"):
        GaitDriveLevel({"debt_steps": -1}, 0)


def test_drive_faulty_thresholds_apply_while_the_world_reports_a_failed_actuator():
    # forward 2.5 cm with 0.15 rad of yaw: off course for the intact body, a step for a lame one
    d = GaitDriveLevel({"period_ticks": 10000, "faulty": {"yaw_tol_rad": 0.2}}, 0)
    drive_step(d, 0)
    assert not drive_step(d, 1, dx=0.025, dyaw=0.15).performed_below
    d.step(LevelInputs(tick=2, phase=1, sense=dict(sense(dx=0.0), faults=[[0, "h"]])))
    out = d.step(LevelInputs(tick=3, phase=1, sense=dict(sense(dx=0.025, dyaw=0.15), faults=[[0, "h"]])))
    assert out.performed_below and d.thresholds(True)["yaw_tol_rad"] == 0.2 and d.thresholds()["yaw_tol_rad"] == 0.1
    for bad, match in (({"speed": 1}, "faulty"), ({"yaw_tol_rad": -1}, "faulty.yaw_tol_rad"), (3, "faulty")):
        with pytest.raises(ValueError, match=match):
            GaitDriveLevel({"faulty": bad}, 0)


def test_drive_carry_counts_one_step_per_minimum_of_net_progress():
    # a trot's half cycle: one push of 3.5 cm, then two ticks back 0.8 cm each: 1.9 cm net
    half = [0.035, -0.008, -0.008]
    for carry, want in ((False, 20), (True, 38)):
        d = GaitDriveLevel({"period_ticks": 10000, "carry": carry}, 0)
        drive_step(d, 0)
        got = sum(drive_step(d, t, dx=half[(t - 1) % 3]).performed_below for t in range(1, 121))
        # 40 half cycles, 77.6 cm at the last push: without carry the 1.5 cm beyond each step
        # is lost and a step takes two half cycles; with it, a step per 2 cm
        assert got == want, (carry, got)
    # carry keeps just under one minimum at most: a 20 cm lurch is one step, not ten
    d = GaitDriveLevel({"period_ticks": 10000, "carry": True}, 0)
    drive_step(d, 0)
    assert [drive_step(d, t, dx=0.2 if t == 1 else 0.0).performed_below for t in range(1, 5)] == \
        [True, False, False, False]
    assert math.isclose(d.acc[FWD][0], 0.999 * 0.02)
    with pytest.raises(ValueError, match="carry"):
        GaitDriveLevel({"carry": 1}, 0)


def test_drive_modes_and_schedule():
    d = GaitDriveLevel({"period_ticks": 2}, 0)
    assert [d.scheduled(t) for t in range(8)] == [0, 0, 1, 1, 2, 2, 3, 3]
    # each tick's output is the command in force at the next tick
    assert [drive_step(d, t).action for t in range(7)] == [0, 1, 1, 2, 2, 3, 3]
    d = GaitDriveLevel({"period_ticks": 2}, 0)
    drive_step(d, 0)
    drive_step(d, 1, dx=0.05)  # leaves backward a 4 cm debt
    drive_step(d, 2)  # backward comes into force at tick 2: progress counts afresh
    assert drive_step(d, 3, dx=-0.03).verdicts_below[BACK]
    d = GaitDriveLevel({"period_ticks": 1000}, 0)
    d.step(LevelInputs(tick=0, phase=0, sense=sense()))
    v = d.step(LevelInputs(tick=1, phase=0, sense=sense(dyaw=-0.2))).verdicts_below
    assert v == (False, False, False, True)  # a right turn
    d.reset_progress()
    assert d.step(LevelInputs(tick=2, phase=0, sense=sense(dx=-0.05))).verdicts_below == (False, True, False, False)
    # belly on the ground never counts
    d.step(LevelInputs(tick=3, phase=0, sense=sense()))
    assert not any(d.step(LevelInputs(tick=4, phase=0, sense=sense(dyaw=0.3, belly=True))).verdicts_below)
    with pytest.raises(ValueError, match="order"):
        GaitDriveLevel({"order": ["sideways"]}, 0)
    with pytest.raises(ValueError, match="unknown"):
        GaitDriveLevel({"speed": 1}, 0)


def test_drive_state_round_trip():
    a = GaitDriveLevel({}, 0)
    for t in range(5):
        drive_step(a, t, dx=0.01)
    b = GaitDriveLevel({}, 0)
    b.load_state_dict(a.state_dict())
    assert drive_step(a, 5, dx=0.015).performed_below == drive_step(b, 5, dx=0.015).performed_below


def test_quantized_state_and_effective_actions():
    s = sense()
    assert quantized_state(s, "paper") == (1, 0, 1, 1, 0, 1, -1, 1, 1, -1, 1, -1, 0, 0, -1, -1)
    c = quantized_state(s, "contact")
    assert c == (1, 1, 1, 0, -1, 1, 1, 1, -1, 0, -1, -1)
    acts = effective_actions(c)
    assert len(acts) == 81
    for u in acts:
        legs = decode_action(int(u))
        # leg0 extended + front: only hold, v_rt, h_rt; leg3 retracted + rear: only hold, v_ex, h_ex
        assert legs[0] in (0, 2, 4) and legs[3] in (0, 1, 3)


def test_prune_faulty_drops_the_moves_of_a_failed_actuator():
    c = quantized_state(sense(), "contact")
    acts = effective_actions(c, frozenset({(0, "h")}))
    assert len(acts) == 54 and set(acts) < set(effective_actions(c))
    assert all(decode_action(int(u))[0] in (0, 2) for u in acts)  # leg0: hold or v_rt only
    lv = LocomotionLevel({"state_features": "posture", "prune_equivalent": True, "prune_faulty": True}, 0)
    s = dict(sense(), faults=[])
    lv.step(LevelInputs(tick=0, phase=0, sense=s, command=0))
    lv.learn(None)
    w = quantized_state(s, "posture")
    assert len(lv.learner._allowed(w)) == 81
    for t in (1, 2):  # the failure shows in the faults reading: leg0's h moves go from then on
        lv.step(LevelInputs(tick=t, phase=0, sense=dict(s, faults=[[0, "h"]]), command=0))
        assert decode_action(lv.prev[2])[0] in (0, 2)
        lv.learn(Judgement(r_g=-1.0, verdicts=(False,) * 4))
    assert len(lv.learner._allowed(w)) == 54
    with pytest.raises(ValueError, match="prune_faulty needs prune_equivalent"):
        LocomotionLevel({"prune_faulty": True}, 0)


def test_locomotion_reinforcements_eqs_16_17():
    lv = LocomotionLevel({"difficult_work_j": 0.35}, 0)
    assert lv.reinforcement(sense(work=0.1)) == (-1.0, 0.0)
    assert lv.reinforcement(sense(work=0.5)) == (-2.0, 0.0)
    assert lv.reinforcement(sense(work=0.1, belly=True)) == (-1.0, -4.0)
    with pytest.raises(ValueError, match="unknown locomotion"):
        LocomotionLevel({"R_x": 1}, 0)


def test_locomotion_step_reports_cost_and_resumes_identically():
    a = LocomotionLevel({"state_features": "contact", "prune_equivalent": True}, 7)
    outs = []
    rows = []
    for t in range(5):
        outs.append(a.step(LevelInputs(tick=t, phase=0, sense=sense(work=0.6), command=t % 4)))
        rows.append(a.learn(Judgement(r_g=-1.0, verdicts=(False,) * 4)))
    assert a.learner.visits(1, quantized_state(sense(), "contact")) > 0  # learn() did update
    assert outs[1].report == -2.0 and rows[1]["r_t"] == -3.0 and rows[1]["judged"] == 0
    assert outs[0].telemetry["judged"] == -1 and "judged" not in rows[0]  # no transition into tick 0
    b = LocomotionLevel({"state_features": "contact", "prune_equivalent": True}, 7)
    b.load_state_dict(a.state_dict())
    j = Judgement(r_g=0.0, performed=True, verdicts=(True, False, True, False))
    for t in range(5, 30):
        i = LevelInputs(tick=t, phase=0, sense=sense(dx=0.01 * (t % 3)), command=t % 4)
        assert a.step(i).action == b.step(i).action
        assert a.learn(j) == b.learn(j)


def test_step_counter():
    c = StepCounter()
    assert c.feed(1, FWD, -2.0, False) is None
    st = c.feed(2, FWD, -1.0, True)
    assert (st.cost, st.ticks, st.first_after_switch) == (3.0, 2, True)
    st = c.feed(3, FWD, -1.0, True)
    assert (st.cost, st.ticks, st.first_after_switch) == (1.0, 1, False)
    c.feed(4, FWD, -2.0, False)  # unfinished, dropped at the switch
    st = c.feed(5, LEFT, -2.0, True)
    assert (st.command, st.cost, st.first_after_switch) == (LEFT, 2.0, True)


def test_converged_at():
    assert converged_at(list(range(39)), [3.0] * 39) is None  # n < 40
    costs = [30.0] * 30 + [3.0] * 70
    ticks = [10 * i for i in range(100)]
    # m_i is the mean of x_(i-19)..x_i; within 10% of F = 3 once the window holds at most 0 of the 30s
    k = converged_at(ticks, costs)
    assert k == ticks[49]
    assert converged_at(ticks, [3.0, 30.0] * 50) == ticks[19]  # a steady alternation converges at once
    noisy = [3.0] * 60 + [30.0] + [3.0] * 39
    assert converged_at(ticks, noisy) == ticks[80]
    assert math.isclose(sum([3.0] * 20) / 20, 3.0)

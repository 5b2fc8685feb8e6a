"""The locomotion level's pure parts, the gait drive's judge, step costs and convergence."""
import re

import pytest

from dacs_bus.harness import PluginHarness
from dacs_bus.plugin import Judgement, LevelInputs
from dacs_bus.readings import Motion, Readings
from services.abm.actions import decode_action
from services.abm.costs import StepCounter, converged_at, final_cost, mean_over_gaits, reached_at
from services.levels.gait_drive import GaitDriveLevel
from services.levels.locomotion import LocomotionLevel, effective_actions, quantized_state
from services.levels.progress import FaultyThresholds, LocomotionJudge, NetProgressJudge, Thresholds

FWD, BACK, LEFT, RIGHT = range(4)
LAME = ((0, "h"),)  # the faults reading of a failed horizontal actuator on leg 0


def sense(dx=0.0, dyaw=0.0, belly=False, work=0.1, faults=()):
    return Readings(motion=Motion(forward=dx, yaw=dyaw), belly_contact=belly, work=work,
                    force_q=((1, 0), (0, 1), (1, -1), (0, 0)), pos_q=((1, 1), (-1, 1), (1, -1), (-1, -1)),
                    force=((1.0, 0.0),) * 4, pos=((0.01, 0.01),) * 4, faults=tuple(faults))


def drive_step(d, t, **kw):
    return d.step(LevelInputs(tick=t, phase=0, sense=sense(**kw)))


def judged(verdicts, commanded, R_g=1.0):
    """A judgement as the drive sends it: a verdict and an r_g (Eq. 15) for every mode."""
    goals = tuple(0.0 if v else -R_g for v in verdicts)
    return Judgement(r_g=goals[commanded], performed=verdicts[commanded], verdicts=tuple(verdicts), goals=goals)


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
    assert all(o.goals_below[FWD] == o.r_g_below for o in got)


def test_drive_wide_swings_earn_one_step_not_one_per_swing():
    # swinging 12 degrees right and back left nets nothing: the debt has no floor,
    # so only the first swing right is a right-turn step
    d = GaitDriveLevel({"period_ticks": 1000}, 0)
    drive_step(d, 0)
    swings = [-0.21 if t % 2 else 0.21 for t in range(1, 13)]
    got = [drive_step(d, t, dyaw=y).verdicts_below for t, y in enumerate(swings, start=1)]
    assert [v[RIGHT] for v in got] == [True] + [False] * 11
    assert [v[LEFT] for v in got] == [False] * 12  # every swing back only pays off left's debt


def test_drive_drops_the_progress_beyond_a_step():
    # a trot's half cycle: one push of 3.5 cm, then two ticks back 0.8 cm each: 1.9 cm net
    half = [0.035, -0.008, -0.008]
    d = GaitDriveLevel({"period_ticks": 10000}, 0)
    drive_step(d, 0)
    got = sum(drive_step(d, t, dx=half[(t - 1) % 3]).performed_below for t in range(1, 121))
    # 40 half cycles, 77.6 cm at the last push: the 1.5 cm beyond each step is lost,
    # so a step takes two half cycles
    assert got == 20, got
    # a 20 cm lurch is one step, not ten, and leaves nothing for the next
    d = GaitDriveLevel({"period_ticks": 10000}, 0)
    drive_step(d, 0)
    assert [drive_step(d, t, dx=0.2 if t == 1 else 0.0).performed_below for t in range(1, 5)] == \
        [True, False, False, False]
    assert d.judge.judge.acc[FWD] == [0.0, 0.0]


def test_drive_faulty_thresholds_apply_while_the_world_reports_a_failed_actuator():
    # forward 2.5 cm with 0.15 rad of yaw: off course for the intact body, a step for a lame one
    d = GaitDriveLevel({"period_ticks": 10000, "faulty": {"yaw_tol_rad": 0.2}}, 0)
    drive_step(d, 0)
    assert not drive_step(d, 1, dx=0.025, dyaw=0.15).performed_below
    d.step(LevelInputs(tick=2, phase=1, sense=sense(dx=0.0, faults=LAME)))
    out = d.step(LevelInputs(tick=3, phase=1, sense=sense(dx=0.025, dyaw=0.15, faults=LAME)))
    assert out.performed_below
    th = d.judge.judge
    assert isinstance(th.current(True), Thresholds)
    assert th.current(True).yaw_tol_rad == 0.2 and th.current(False).yaw_tol_rad == 0.1
    assert th.current(True).forward_min_m == th.current(False).forward_min_m == 0.02  # unset: the same
    for bad, match in (({"speed": 1}, "faulty.speed: unknown parameter"),
                       ({"yaw_tol_rad": -1}, "faulty.yaw_tol_rad: expected a number >= 0, got -1"),
                       (3, "faulty: expected a table")):
        with pytest.raises(ValueError, match=re.escape(match)):
            GaitDriveLevel({"faulty": bad}, 0)
    with pytest.raises(ValueError, match=re.escape("step.yaw_tol_rad: expected a number >= 0, got -1")):
        GaitDriveLevel({"step": {"yaw_tol_rad": -1}}, 0)


def test_drive_modes_and_schedule():
    d = GaitDriveLevel({"period_ticks": 2}, 0)
    assert [d.scheduled(t) for t in range(8)] == [0, 0, 1, 1, 2, 2, 3, 3]
    # each tick's output is the command in force at the next tick
    assert [drive_step(d, t).action for t in range(7)] == [0, 1, 1, 2, 2, 3, 3]
    d = GaitDriveLevel({"period_ticks": 2}, 0)
    drive_step(d, 0)
    drive_step(d, 1, dx=0.05)  # leaves backward a 5 cm debt
    drive_step(d, 2)  # backward comes into force at tick 2: progress counts afresh
    assert drive_step(d, 3, dx=-0.03).verdicts_below[BACK]
    d = GaitDriveLevel({"period_ticks": 1000}, 0)
    d.step(LevelInputs(tick=0, phase=0, sense=sense()))
    v = d.step(LevelInputs(tick=1, phase=0, sense=sense(dyaw=-0.2))).verdicts_below
    assert v == (False, False, False, True)  # a right turn, leaving left a 0.2 rad debt
    d.judge.judge.restart()  # progress counts afresh: the debt is gone
    assert d.step(LevelInputs(tick=2, phase=0, sense=sense(dyaw=0.06))).verdicts_below == (False, False, True, False)
    assert d.step(LevelInputs(tick=3, phase=0, sense=sense(dx=-0.05))).verdicts_below == (False, True, False, False)
    # belly on the ground never counts
    d.step(LevelInputs(tick=4, phase=0, sense=sense()))
    assert not any(d.step(LevelInputs(tick=5, phase=0, sense=sense(dyaw=0.3, belly=True))).verdicts_below)
    assert d.step(LevelInputs(tick=6, phase=0, sense=sense(dyaw=0.3))).verdicts_below[LEFT]  # off the belly: a turn
    with pytest.raises(ValueError, match="order"):
        GaitDriveLevel({"order": ["sideways"]}, 0)
    with pytest.raises(ValueError, match="order: expected a non-empty list"):
        GaitDriveLevel({"order": []}, 0)
    with pytest.raises(ValueError, match="speed: unknown parameter"):
        GaitDriveLevel({"speed": 1}, 0)


def test_drive_a_gap_or_a_reset_is_no_move_to_judge():
    h = PluginHarness(GaitDriveLevel({"order": ["forward"]}, 0))
    outs = [h.step(sense(dx=0.015)) for _ in range(2)]
    assert [o.verdicts_below for o in outs] == [(), (False, False, False, False)]
    # the robot was put back: the 5 cm "move" into this tick is none, and no judgement goes down
    out = h.step(Readings(motion=Motion(forward=0.05), reset=True))
    assert out.verdicts_below == () and not out.performed_below and h.rows[-1]["judged"] == -1
    # the count restarted at the reset (the 1.5 cm before it are gone): a step 3 cm after it
    assert [h.step(sense(dx=0.015)).performed_below for _ in range(2)] == [False, True]


def test_drive_state_round_trip():
    a = GaitDriveLevel({}, 0)
    for t in range(4):
        drive_step(a, t, dx=0.01)  # a step at tick 2, then 1 cm toward the next
    b = GaitDriveLevel({}, 0)
    b.load_state_dict(a.state_dict())
    fresh = GaitDriveLevel({}, 0)
    oa, ob = drive_step(a, 4, dx=0.015), drive_step(b, 4, dx=0.015)
    assert oa.performed_below and ob.performed_below  # 2.5 cm: the resumed drive kept the 1 cm and its last tick
    assert (oa.verdicts_below, oa.potentials_below) == (ob.verdicts_below, ob.potentials_below)
    assert not drive_step(fresh, 4, dx=0.015).performed_below


def test_judge_potentials_of_a_forward_step():
    j = LocomotionJudge()
    assert j(sense(), None, FWD) == Judgement()  # nothing to judge at the first tick
    # 1 cm forward: forward's potential 0 -> 0.5, backward's 0 -> -0.5 (a debt), the turns' stay 0
    a = j(sense(dx=0.01), FWD, FWD)
    assert a.potentials == ((0.0, 0.5), (0.0, -0.5), (0.0, 0.0), (0.0, 0.0))
    assert a.goals == (-1.0,) * 4 and a.r_g == -1.0 and not a.performed
    # 1 cm more: forward performed; a performed step's "after" potential is 0
    b = j(sense(dx=0.01), FWD, FWD)
    assert b.performed and b.verdicts == (True, False, False, False) and b.goals == (0.0, -1.0, -1.0, -1.0)
    assert b.potentials[FWD] == (0.5, 0.0) and b.potentials[BACK] == (-0.5, -1.0)
    # the shaped r_g telescopes over the step: the discounted sum is gamma^k Phi_end - Phi_start = 0
    g = 0.9
    f1, f2 = (x.goals[FWD] + g * x.potentials[FWD][1] - x.potentials[FWD][0] for x in (a, b))
    assert f1 + g * f2 == pytest.approx(a.goals[FWD] + g * b.goals[FWD])
    # a debt's potential is clipped at -2 steps
    for _ in range(3):
        c = j(sense(dx=0.01), FWD, FWD)
    assert c.potentials[BACK] == (-2.0, -2.0)
    # backward comes into force: its progress (and every mode's) counts afresh
    j(sense(dx=0.005), FWD, BACK)
    d = j(sense(dx=-0.01), BACK, BACK)
    assert d.potentials[BACK] == (0.0, 0.5) and d.potentials[FWD] == (0.0, -0.5) and d.r_g == -1.0


def test_judge_potentials_follow_the_faulty_thresholds():
    th = FaultyThresholds(yaw_min_rad=0.1)
    j = LocomotionJudge(judge=NetProgressJudge(faulty=th))
    j(sense(faults=LAME), None, LEFT)
    # 0.06 rad left: a step for the intact body, 60% of one for a lame one
    out = j(sense(dyaw=0.06, faults=LAME), LEFT, LEFT)
    assert not out.performed and out.potentials[LEFT] == pytest.approx((0.0, 0.6))
    intact = LocomotionJudge(judge=NetProgressJudge(faulty=th))
    intact(sense(), None, LEFT)
    out = intact(sense(dyaw=0.06), LEFT, LEFT)
    assert out.performed and out.potentials[LEFT] == (0.0, 0.0)


def test_drive_sends_the_judges_potentials_down():
    h = PluginHarness(GaitDriveLevel({"order": ["left"], "step": {"yaw_min_rad": 0.1}}, 0))
    outs = [h.step(sense(dyaw=0.04)) for _ in range(4)]
    assert outs[0].potentials_below == ()
    assert [o.potentials_below[LEFT] for o in outs[1:]] == [pytest.approx(p) for p in ((0.0, 0.4), (0.4, 0.8),
                                                                                       (0.8, 0.0))]
    assert [o.performed_below for o in outs] == [False, False, False, True]
    assert h.sent[1].down.potentials[RIGHT] == pytest.approx([0.0, -0.4])  # on the bus too


def test_quantized_state_and_effective_actions():
    s = sense()
    assert quantized_state(s, "paper") == (1, 0, 1, 1, 0, 1, -1, 1, 1, -1, 1, -1, 0, 0, -1, -1)
    c = quantized_state(s, "contact")
    assert c == (1, 1, 1, 0, -1, 1, 1, 1, -1, 0, -1, -1)
    assert quantized_state(s, "posture") == (1, 1, -1, 1, 1, -1, -1, -1)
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
    lv.step(LevelInputs(tick=0, phase=0, sense=sense(), command=0))
    lv.learn(None)
    w = quantized_state(sense(), "posture")
    assert len(lv.abm.learner._allowed(w)) == 81
    for t in (1, 2):  # the failure shows in the faults reading: leg0's h moves go from then on
        out = lv.step(LevelInputs(tick=t, phase=0, sense=sense(faults=LAME), command=0))
        assert out.action[0] in (0, 2) and lv.abm.faults == [[0, "h"]]
        lv.learn(judged((False,) * 4, FWD))
    assert len(lv.abm.learner._allowed(w)) == 54
    # without prune_faulty a failed actuator's moves stay
    plain = LocomotionLevel({"prune_faulty": False}, 0)
    plain.step(LevelInputs(tick=0, phase=0, sense=sense(faults=LAME), command=0))
    assert len(plain.abm.learner._allowed(w)) == 81
    with pytest.raises(ValueError, match="prune_faulty: needs prune_equivalent"):
        LocomotionLevel({"prune_equivalent": False}, 0)


def test_locomotion_reinforcements_eqs_16_17():
    lv = LocomotionLevel({"difficult_work_j": 0.35}, 0)
    assert (lv.effort(sense(work=0.1)), lv.pain(sense(work=0.1))) == (-1.0, 0.0)
    assert (lv.effort(sense(work=0.5)), lv.pain(sense(work=0.5))) == (-2.0, 0.0)
    assert (lv.effort(sense(work=0.1, belly=True)), lv.pain(sense(work=0.1, belly=True))) == (-1.0, -4.0)
    costs = LocomotionLevel({"R_low": 0.5, "R_high": 3.0, "R_s": 6.0}, 0).cfg  # BodyCosts, default 0.35 J
    assert (costs.effort(sense(work=0.35)), costs.effort(sense(work=0.36)), costs.pain(sense(belly=True))) == \
        (-0.5, -3.0, -6.0)
    with pytest.raises(ValueError, match="R_x: unknown parameter"):
        LocomotionLevel({"R_x": 1}, 0)
    with pytest.raises(ValueError, match="R_s: expected a number >= 0"):
        LocomotionLevel({"R_s": -4}, 0)


def test_locomotion_step_reports_cost_and_resumes_identically():
    a = LocomotionLevel({"state_features": "contact", "mask_faulty": False}, 7)
    outs = []
    rows = []
    for t in range(5):
        outs.append(a.step(LevelInputs(tick=t, phase=0, sense=sense(work=0.6), command=t % 4)))
        rows.append(a.learn(Judgement(r_g=-1.0, verdicts=(False,) * 4)))
    assert a.abm.learner.visits(1, quantized_state(sense(), "contact")) > 0  # learn() did update
    assert outs[1].report == -2.0 and rows[1]["r_t"] == -3.0 and rows[1]["judged"] == 0
    assert outs[0].telemetry["judged"] == -1 and "judged" not in rows[0]  # no transition into tick 0
    b = LocomotionLevel({"state_features": "contact", "mask_faulty": False}, 7)
    b.load_state_dict(a.state_dict())
    j = judged((True, False, True, False), FWD)
    acts = []
    for t in range(5, 30):
        i = LevelInputs(tick=t, phase=0, sense=sense(dx=0.01 * (t % 3)), command=t % 4)
        acts.append(a.step(i).action)
        assert acts[-1] == b.step(i).action
        assert a.learn(j) == b.learn(j)
    assert len({tuple(x) for x in acts}) > 1  # it explored: equal actions were not a fixed choice
    assert a.abm.learner.visits(3, quantized_state(sense(), "contact")) == \
        b.abm.learner.visits(3, quantized_state(sense(), "contact")) > 0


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


def test_reached_at_measures_against_a_level_not_the_runs_own_end():
    ticks = [10 * i for i in range(100)]
    falling = [30.0] * 30 + [6.0] * 30 + [3.0] * 40  # still falling: converged late by its own end
    # within 10% of 3 once the window holds at most two 6s: ends at index 77
    assert converged_at(ticks, falling) == ticks[77]
    assert reached_at(ticks, falling, 6.0) == ticks[49]  # at most 6.6: the first window without a 30
    assert reached_at(ticks, falling, 3.0) == ticks[77]
    assert reached_at(ticks, falling, 2.0) is None  # never within 10% of 2
    assert reached_at(ticks, [6.0] * 50 + [9.0] * 50, 6.0) is None  # must stay there to the end
    assert reached_at(ticks[:19], [1.0] * 19, 6.0) is None  # fewer steps than the window
    assert final_cost([1.0] * 80 + [2.0] * 20) == 2.0 and final_cost([]) is None
    assert final_cost([5.0] * 100 + [1.0] * 25) == (5.0 * 0 + 1.0 * 25) / 25  # the last ceil(0.2 n)


def test_mean_over_gaits_averages_each_gaits_rolling_mean_once_all_have_a_window():
    gaits = {"forward": ([0, 2, 4], [1.0, 3.0, 5.0]), "left": ([1, 3], [10.0, 20.0])}
    assert mean_over_gaits(gaits, window=2) == ([3, 4], [(2.0 + 15.0) / 2, (4.0 + 15.0) / 2])
    assert mean_over_gaits({"forward": ([0], [1.0]), "left": ([], [])}, window=1) == ([], [])


def test_the_pruned_equivalent_of_any_frame_is_an_effective_action():
    import itertools

    from services.abm.actions import encode_action
    from services.levels.locomotion import effective_actions, pruned_equivalent

    state = (1, -1, -1, 1, 1, 1, -1, -1)   # posture: per leg (pos_v, pos_h)
    allowed = set(effective_actions(state).tolist())
    for frame in itertools.product(range(5), repeat=4):
        eq = pruned_equivalent(frame, state)
        assert encode_action(eq) in allowed
        assert all(a == e or e == 0 for a, e in zip(frame, eq))   # only redundant commands become holds
    assert pruned_equivalent((1, 1, 4, 3), state) == (0, 1, 4, 3)   # leg0 is down already; the others move

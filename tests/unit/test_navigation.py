"""The navigation ABM and the hunger drive, driven by the harness (no Zenoh, no PyBullet)."""
from __future__ import annotations

import math

import pytest

from dacs_bus.harness import PluginHarness
from dacs_bus.plugin import Judgement
from dacs_bus.readings import Motion, Readings
from services.levels.hunger import HungerDrive
from services.levels.navigation import NavigationLevel
from services.levels.progress import MODES

FORWARD = MODES.index("forward")


def test_its_own_transition_ends_when_locomotion_makes_a_step():
    nav = NavigationLevel({"max_ticks": 50, "below_steps": 1}, seed=1)
    h = PluginHarness(nav, above=True, below=True)
    here = Readings(food_bearing=0.0, food_distance=2.0)
    state = nav.classify(here)
    judged = Judgement(r_g=-1.0, verdicts=(False,), goals=(-1.0,))
    u = h.step(here).action
    h.learn(judged)
    step = Readings(motion=Motion(forward=0.01), food_bearing=0.0, food_distance=2.0)
    for t in (1, 2):  # locomotion made no step of mode u yet: the same state, the same action, nothing learned
        assert h.step(step, command=0, report_below=-1.0).action == u
        h.learn(judged)
    assert nav.abm.learner.visits(0, state) == 0
    # a step of mode u: 5 cm forward or back, or 0.1 rad left or right
    sign = 1.0 if u in (0, 2) else -1.0
    motion = Motion(forward=0.05 * sign) if u < 2 else Motion(yaw=0.1 * sign)
    h.step(Readings(motion=motion, food_bearing=0.0, food_distance=2.0), command=0, report_below=-1.0)
    h.learn(judged)
    assert nav.abm.learner.visits(0, state) == 1  # locomotion performed: the own transition ended


def test_smell_state_wall_and_fall_pain():
    nav = NavigationLevel({}, seed=0)
    s = Readings(food_bearing=math.radians(90), food_distance=0.3, wall_contact=True, substance="mud")
    assert nav.observe(s) == (2, 0, 1, 0, 0)  # 8 sectors of 45 degrees: 90 is the third; band 0: near
    assert nav.pain(s) == -2.0
    assert nav.pain(Readings(fell=True)) == -50.0
    assert nav.observe(Readings())[0] == -1  # no food in the world


def test_the_hunger_drive_judges_eating_and_sends_its_potential():
    h = PluginHarness(HungerDrive({"shaping_m": 0.5, "jump_m": 1.0}, seed=0))
    h.step(Readings(food_distance=1.0))
    out = h.step(Readings(food_distance=0.5))
    assert not out.performed_below and out.r_g_below == -1.0 and out.potentials_below == ((-2.0, -1.0),)
    out = h.step(Readings(food_distance=1.5, food_eaten=1))
    assert out.performed_below and out.r_g_below == 0.0 and out.potentials_below == ((-1.0, 0.0),)


def test_it_learns_to_walk_toward_the_smell():
    """A scripted world: forward brings the food 10 cm closer, anything else does not;
    eating puts it 1 m ahead again. The hunger drive judges; the greedy action ahead is forward."""
    nav = NavigationLevel({"max_ticks": 5, "shaping": 1.0, "learner": {"gamma": 0.95, "q_init": -20.0}}, seed=3)
    hunger = HungerDrive({"shaping_m": 0.1}, seed=0)
    hn, hh = PluginHarness(nav, above=True, below=True), PluginHarness(hunger)
    dist, action, meals = 1.0, None, 0
    for t in range(3000):
        eaten = 0
        if action == FORWARD:
            dist -= 0.1
            if dist < 0.05:
                dist, eaten = 1.0, 1
                meals += 1
        sense = Readings(food_bearing=0.0, food_distance=dist, food_eaten=eaten)
        top = hh.step(sense)
        action = hn.step(sense, command=0 if t else None, report_below=-1.0 if t else None).action
        hn.learn(Judgement(r_g=top.r_g_below, performed=top.performed_below, verdicts=top.verdicts_below,
                           goals=top.goals_below, potentials=top.potentials_below))
    state = nav.classify(Readings(food_bearing=0.0, food_distance=1.0))
    assert nav.abm.learner.greedy(0, state) == FORWARD
    assert meals > 100  # most of the run walks straight to the food


@pytest.mark.parametrize("bad,match", [({"sectors": 0}, "sectors: expected an int >= 1"),
                                       ({"learner_kind": "hybrid"}, "learner_kind: expected one of"),
                                       ({"R_wall": -1}, "R_wall")])
def test_bad_parameters_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        NavigationLevel(bad, seed=0)


def test_the_hand_written_navigator_steers_to_the_smell_and_the_random_one_is_seeded():
    from services.levels.navigators import RandomNavigator, SteerNavigator

    steer = SteerNavigator({}, seed=0)
    assert steer.choose(Readings(food_bearing=0.1, food_distance=1.0)) == FORWARD
    assert steer.choose(Readings(food_bearing=1.0, food_distance=1.0)) == MODES.index("left")
    assert steer.choose(Readings(food_bearing=-1.0, food_distance=1.0)) == MODES.index("right")
    assert steer.choose(Readings(wall_contact=True, food_distance=1.0)) == MODES.index("backward")
    picks = [[RandomNavigator({}, seed=s).choose(Readings()) for _ in range(1)] for s in (1, 1, 2)]
    a, b = RandomNavigator({}, seed=5), RandomNavigator({}, seed=5)
    assert [a.choose(Readings()) for _ in range(20)] == [b.choose(Readings()) for _ in range(20)]
    assert len({a.choose(Readings()) for _ in range(50)}) == 4 and picks[0] == picks[1]
    # a decision is kept until locomotion makes a step or max_ticks pass
    h = PluginHarness(SteerNavigator({"max_ticks": 3}, seed=0), above=True, below=True)
    acts = [h.step(Readings(food_bearing=0.0, food_distance=1.0)).action]
    h.learn(None)
    for t in range(1, 4):
        acts.append(h.step(Readings(food_bearing=2.0, food_distance=1.0), command=0, report_below=-1.0).action)
        h.learn(None)
    assert acts == [FORWARD, FORWARD, FORWARD, MODES.index("left")]


def test_sector_and_band_readings_hold_until_past_the_edge():
    from services.levels.navigation import distance_band, smell_sector

    edges = (0.3, 0.6, 1.2)
    assert [distance_band(d, edges) for d in (0.1, 0.3, 0.59, 0.61, 2.0, -1.0)] == [0, 1, 1, 2, 3, 0]
    # 20% past the edge: band 1 (0.3..0.6) holds from 0.24 to 0.72
    assert distance_band(0.7, edges, last=1, h=0.2) == 1 and distance_band(0.73, edges, last=1, h=0.2) == 2
    assert distance_band(0.25, edges, last=1, h=0.2) == 1 and distance_band(0.23, edges, last=1, h=0.2) == 0
    w = 45.0  # 8 sectors; sector 1 (45 deg) holds up to 22.5 + 9 deg past either edge
    assert smell_sector(math.radians(70), 1.0, 8) == 2
    assert smell_sector(math.radians(70), 1.0, 8, last=1, h=0.2) == 1
    assert smell_sector(math.radians(45 + w * 0.7 + 1), 1.0, 8, last=1, h=0.2) == 2
    assert smell_sector(math.radians(-20), 1.0, 8, last=0, h=0.2) == 0  # wraps round 0
    assert smell_sector(math.radians(200), 1.0, 8, last=0, h=0.2) == 4
    assert smell_sector(0.0, -1.0, 8, last=3, h=0.2) == -1  # no food


def test_the_calibration_weighs_the_potential_by_the_gaits_cost_of_a_unit():
    from services.abm.calibration import ShapingCalibration

    cal = ShapingCalibration(prior=1.0, forget=0.99, min_ticks=20)
    for _ in range(22):  # (forgetting) 20.0 ticks
        cal.add(2.0, 0.8)
    assert cal.weight == 1.0  # the prior until min_ticks
    cal.add(2.0, 0.8)
    assert cal.weight == pytest.approx(2.5)  # 2 per tick over 0.8 potential units per tick
    for _ in range(600):  # the gait slows: the weight follows
        cal.add(2.0, 0.4)
    assert cal.weight == pytest.approx(5.0, rel=0.02)
    fault = ShapingCalibration(prior=1.0, forget=0.999, min_ticks=20)
    for _ in range(2000):
        fault.add(2.0, 0.8)
    fault.readapt()  # a fault: what was measured counts as 20 ticks
    for _ in range(200):
        fault.add(2.0, 0.4)
    assert fault.weight == pytest.approx(2.0 * 220 / (0.8 * 20 + 0.4 * 200), rel=0.03)  # ~4.6, not ~2.9
    for _ in range(600):
        cal.add(2.0, -0.1)  # walking away: no gain; the weight stops at what it can tell
    assert cal.weight == 1.0
    again = ShapingCalibration(prior=1.0, forget=0.99, min_ticks=20)
    again.load_state_dict(cal.state_dict())
    assert again == cal


def test_calibrated_shaping_makes_an_aliased_walk_cost_nothing_net_whatever_the_distance():
    """The smell sector hides the distance. Walking at the food costs 2 a tick (locomotion's
    report and the drive's r_g) and gains 0.8 of the drive's potential (-d / 1 cm) a tick.
    With the potential's weight fixed at 1 the learner sees -1.2 a tick, so the aliased
    state's cost to go is ~ -150 per metre it hides; calibrated, it sees ~0 a tick."""
    class Walker(NavigationLevel):  # walks at the food (the test is about what the learner sees)
        def allowed(self, state):
            return [FORWARD]

    def walk(calibrate: bool) -> list[float]:
        nav = Walker({"max_ticks": 1, "shaping": 1.0, "calibrate_shaping": calibrate,
                               "learner": {"gamma": 1.0}}, seed=1)
        seen = []
        update = nav.abm.learner.update
        nav.abm.learner.update = lambda s, u, w, outs: (
            seen.append(outs[0].r_t) if u == FORWARD and not outs[0].performed else None,
            update(s, u, w, outs))
        h = PluginHarness(nav, above=True, below=True)
        t = 0
        for start in (0.5, 2.5, 0.5, 2.5):  # metres to the food
            d = start
            h.step(Readings(food_bearing=0.0, food_distance=d), command=0 if t else None,
                   report_below=-1.0 if t else None)
            h.learn(None)
            t += 1
            while d > 0.0:
                d2 = round(d - 0.008, 6)
                eaten = d2 <= 0.0
                h.step(Readings(motion=Motion(forward=0.008), food_bearing=0.0, food_distance=max(d2, 0.0),
                                food_eaten=int(eaten)), command=0, report_below=-1.0)
                h.learn(Judgement(r_g=0.0 if eaten else -1.0, performed=eaten, verdicts=(eaten,),
                                  goals=(0.0 if eaten else -1.0,),
                                  potentials=((-d / 0.01, 0.0 if eaten else -d2 / 0.01),)))
                d, t = d2, t + 1
        return seen[100:]  # after the calibration's first ticks

    fixed, calibrated = walk(False), walk(True)
    assert sum(fixed) / len(fixed) == pytest.approx(-1.2, abs=0.01)
    assert abs(sum(calibrated) / len(calibrated)) < 0.02 and max(abs(x) for x in calibrated) < 0.1


def test_an_item_coming_back_nearer_is_no_progress_of_the_robots():
    """A respawn makes the smell's distance jump; the drive's potential stays continuous
    over it (what the navigation level sums per transition is the robot's own approach)."""
    h = PluginHarness(HungerDrive({"shaping_m": 0.01}, seed=0))
    pots = [h.step(Readings(food_distance=d)).potentials_below for d in (2.0, 1.99, 0.6, 0.59)]
    assert pots[1:] == [((-200.0, -199.0),), ((-199.0, -199.0),), ((-199.0, -198.0),)]
    assert [round(b - a, 6) for ((a, b),) in pots[1:]] == [1.0, 0.0, 1.0]  # 1 cm, the jump, 1 cm
    out = h.step(Readings(food_distance=0.3, food_eaten=1))  # a meal ends the episode: Phi = 0 after it
    assert out.performed_below and out.potentials_below == ((-198.0, 0.0),)
    assert h.step(Readings(food_distance=0.29)).potentials_below[0] == pytest.approx((-30.0, -29.0))  # afresh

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
    assert nav.observe(s) == (2, 1, 1, 0, 1, 0)  # 8 sectors of 45 degrees: 90 is the third
    assert nav.pain(s) == -2.0
    assert nav.pain(Readings(fell=True)) == -50.0
    assert nav.observe(Readings())[0] == -1  # no food in the world


def test_the_hunger_drive_judges_eating_and_sends_its_potential():
    h = PluginHarness(HungerDrive({"shaping_m": 0.5}, seed=0))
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

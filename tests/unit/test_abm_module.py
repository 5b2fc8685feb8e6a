"""The ABM building block: Eq. 1, its own (semi-Markov) transitions, the judge's verdicts."""
from __future__ import annotations

import numpy as np
import pytest

from dacs_bus.params import parse
from services.abm.abm import ABM, ABMParams
from services.abm.learners import make_learner
from services.abm.protocol import Outcome
from services.levels.navigation import smell_sector


def abm(**kw) -> ABM:
    p = parse(ABMParams, {"learner": {"gamma": 0.5, "eta": 1.0, "q_init": -8.0}, **kw})
    return ABM(p, n_commands=2, n_actions=3, seed=1)


def test_one_tick_transitions_are_the_papers_rule():
    """max_ticks = 1: each tick's transition is learned by Eqs. 4-8, as the learner alone would."""
    a = abm()
    ref = make_learner("td", {"gamma": 0.5, "eta": 1.0, "q_init": -8.0}, n_actions=3, seed=1)
    states = [(0,), (1,), (1,), (2,), (0,)]
    prev = None
    for t, w in enumerate(states):
        u = a.sense(t, 0, w, r_e=-1.0, r_s=0.0)
        ur = ref.act(0, w)
        assert u == ur
        a.judged(-1.0, False)
        if prev is not None:
            ref.update(prev[0], prev[1], w, (Outcome(0, -2.0, False),))
        prev = (w, ur)
    for s in states:
        assert np.array_equal(a.learner.evaluations(0, s), ref.evaluations(0, s))


def test_a_transition_lasts_until_the_state_changes_and_sums_its_costs():
    a = abm(max_ticks=100)
    u0 = a.sense(0, 0, (0,), 0.0, 0.0)
    a.judged(0.0, False)
    for t in (1, 2, 3):  # the same state: the same action, nothing learned yet
        assert a.sense(t, 0, (0,), -1.0, -0.5) == u0
        a.judged(-1.0, False)
        assert a.learner.visits(0, (0,)) == 0
    a.sense(4, 0, (1,), -1.0, 0.0)  # the state changed: the transition (4 ticks) ends here
    a.judged(-1.0, False)
    # r = 4 ticks of r_e -1 and r_g -1, three of r_s -0.5: -9.5; e = -9.5 + 0.5 * (-8) - (-8)
    assert a.learner.evaluations(0, (0,))[u0] == pytest.approx(-9.5 - 4.0)
    assert a.learner.visits(0, (0,)) == 1


def test_the_below_performing_or_max_ticks_end_a_transition():
    a = abm(max_ticks=3)
    a.sense(0, 0, (0,), 0.0, 0.0)
    a.judged(0.0, False)
    a.sense(1, 0, (0,), -1.0, 0.0, below_done=True)
    a.judged(0.0, False)
    assert a.learner.visits(0, (0,)) == 1
    for t in (2, 3, 4):
        a.sense(t, 0, (0,), -1.0, 0.0)
        a.judged(0.0, False)
    assert a.learner.visits(0, (0,)) == 2  # ticks 2-4: max_ticks


def test_a_performed_command_ends_the_transition_with_no_future_cost():
    a = abm(max_ticks=100)
    u = a.sense(0, 1, (0,), 0.0, 0.0)
    a.judged(0.0, False)
    a.sense(1, 1, (0,), -1.0, 0.0)
    a.judged(0.0, True)  # Eq. 6: Q_virtual = 0
    assert a.learner.evaluations(1, (0,))[u] == pytest.approx(-1.0)


def test_every_commands_verdicts_and_the_judges_shaping():
    a = abm(shaping=2.0)
    u = a.sense(0, 0, (0,), 0.0, 0.0)
    a.judged(0.0, False)
    a.sense(1, 0, (1,), -1.0, 0.0)
    a.judged(-1.0, False, verdicts=(False, True), goals=(-1.0, 0.0), potentials=((0.0, 0.5), (0.5, 0.0)))
    q0, q1 = a.learner.evaluations(0, (0,))[u], a.learner.evaluations(1, (0,))[u]
    # command 0: r_g -1 + 2 * (0.5 * 0.5 - 0) = -0.5, r_t = -1.5, e = -1.5 + 0.5 * -8 + 8
    assert q0 == pytest.approx(-1.5 - 4.0)
    # command 1: performed: r_g 0 + 2 * (0 - 0.5) = -1, r_t = -2, Q_virtual = 0
    assert q1 == pytest.approx(-2.0)


def test_a_checkpoint_mid_transition_continues_identically():
    def run(split: bool):
        a = abm(max_ticks=5)
        out = []
        for t in range(30):
            if split and t == 13:
                b = abm(max_ticks=5)
                b.load_state_dict(a.state_dict())
                a = b
            out.append(a.sense(t, t // 10 % 2, (t // 4 % 3,), -1.0, 0.0))
            a.judged(-1.0, t % 7 == 0)
        return out, a.learner.state_dict()["tables"]
    assert run(False) == run(True)


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="max_ticks: expected an int >= 1"):
        parse(ABMParams, {"max_ticks": 0})
    with pytest.raises(ValueError, match="learner.gamma"):
        abm(learner={"gamma": 2.0})


@pytest.mark.parametrize("deg,sector", [(0, 0), (29, 0), (31, 1), (-31, 5), (179, 3), (-90, 4)])
def test_smell_sectors_count_counter_clockwise_from_ahead(deg, sector):
    assert smell_sector(np.radians(deg), 1.0, 6) == sector
    assert smell_sector(0.0, -1.0, 6) == -1

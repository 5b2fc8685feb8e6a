"""Eq. 1 (reinforcement), Eqs. 11-12 (joint leg actions), state keys."""
import itertools

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.abm.actions import N_ACTIONS, action_names, decode_action, encode_action
from services.abm.reinforcement import (ReinforcementWeights, goal_reinforcement,
                                        total_reinforcement)
from services.abm.statekeys import key_from_wire, key_to_wire, norm_key


def test_eq1_total_reinforcement_default_weights():
    # paper's values: r_e = -R_low = -1, r_g = -R_g = -1, r_s = -R_s = -4
    assert total_reinforcement(-1.0, -1.0, -4.0) == -6.0
    assert ReinforcementWeights().total(-2.0, 0.0, 0.0) == -2.0


def test_eq1_total_reinforcement_weighted():
    w = ReinforcementWeights(a_e=0.5, a_g=2.0, a_s=0.25)
    assert w.total(-2.0, -1.0, -4.0) == pytest.approx(0.5 * -2 + 2.0 * -1 + 0.25 * -4)
    assert total_reinforcement(-2.0, -1.0, -4.0, 0.5, 2.0, 0.25) == w.total(-2.0, -1.0, -4.0)
    assert w.shared(-2.0, -4.0) == pytest.approx(-2.0)


def test_eq15_goal_reinforcement():
    assert goal_reinforcement(True) == 0.0
    assert goal_reinforcement(False) == -1.0
    assert goal_reinforcement(False, R_g=2.5) == -2.5


def test_actions_leg0_least_significant():
    assert N_ACTIONS == 625
    assert encode_action([1, 0, 0, 0]) == 1
    assert encode_action([0, 1, 0, 0]) == 5
    assert encode_action([0, 0, 0, 4]) == 4 * 125
    assert decode_action(7) == (2, 1, 0, 0)
    assert action_names(encode_action([0, 1, 2, 3])) == ("hold", "v_ex", "v_rt", "h_ex")


def test_actions_round_trip_and_range():
    seen = set()
    for legs in itertools.product(range(5), repeat=4):
        u = encode_action(legs)
        assert decode_action(u) == legs
        seen.add(u)
    assert seen == set(range(625))
    with pytest.raises(ValueError):
        decode_action(625)
    with pytest.raises(ValueError):
        encode_action([5, 0, 0, 0])
    assert decode_action(encode_action([2, 1], n_options=3), n_legs=2, n_options=3) == (2, 1)


keys = st.recursive(st.integers(-2**62, 2**62) | st.text(max_size=5),
                    lambda inner: st.tuples(inner, inner) | st.tuples(inner), max_leaves=8)


@given(keys)
def test_state_keys_survive_msgpack(k):
    wire = msgpack.unpackb(msgpack.packb(key_to_wire(norm_key(k))), raw=False)
    assert key_from_wire(wire) == k


@given(st.lists(st.integers(0, 4), min_size=1, max_size=6))
def test_encode_decode_property(legs):
    assert decode_action(encode_action(legs), n_legs=len(legs)) == tuple(legs)

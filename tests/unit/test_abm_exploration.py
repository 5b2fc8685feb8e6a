"""The exploration term zeta of Eq. 3: a random bonus that decays in the visits."""
import numpy as np
import pytest

from dacs_bus.params import parse
from services.abm.exploration import ExplorationParams, RandomBonus, argmax_random_tie


def rng(seed=0):
    return np.random.Generator(np.random.PCG64(seed))


def bonus(**kw):
    return RandomBonus(ExplorationParams(**kw))


def test_the_scale_decays_with_visits():
    rb = bonus(z0=2.0, n0=10)
    assert [rb.scale(n) for n in (0, 10, 30)] == [2.0, 1.0, 0.5]


def test_random_bonus_explores_less_with_visits():
    q = np.array([-1.0, -1.5, -3.0, -8.0])
    rb, g = bonus(z0=4.0, n0=5), rng(1)

    def non_greedy(n):
        return sum(rb.select(q, n, g) != 0 for _ in range(2000))
    early, late = non_greedy(0), non_greedy(500)
    assert early > 500 and late == 0   # late: scale 0.04 < gap 0.5


def test_zeta_zero_is_argmax_and_ties_are_random_but_seeded():
    g = bonus(z0=0.0)
    q = np.array([-3.0, -1.0, -2.0])
    assert all(g.select(q, 0, rng(s)) == 1 for s in range(20))
    tied = np.array([-1.0, -2.0, -1.0, -1.0])
    picks = [g.select(tied, 0, rng(s)) for s in range(200)]
    assert set(picks) == {0, 2, 3}
    r1, r2 = rng(7), rng(7)
    assert [argmax_random_tie(tied, r1) for _ in range(50)] == \
           [argmax_random_tie(tied, r2) for _ in range(50)]
    # a unique maximum consumes no randomness
    r = rng(9)
    before = r.bit_generator.state
    argmax_random_tie(q, r)
    assert r.bit_generator.state == before


def test_allowed_restricts_choice():
    q = np.array([0.0, -1.0, -2.0, -3.0])
    allowed = np.array([2, 3])
    g = rng(4)
    assert {bonus(z0=10.0).select(q, 0, g, allowed) for _ in range(200)} == {2, 3}
    assert bonus(z0=0.0).select(q, 0, rng(), allowed) == 2
    with pytest.raises(ValueError, match="no allowed action"):
        bonus().select(q, 0, rng(), np.array([], dtype=int))


def test_params_are_checked_however_built():
    assert parse(ExplorationParams, {"z0": 3, "n0": 7}) == ExplorationParams(z0=3.0, n0=7.0)
    with pytest.raises(ValueError, match="z0: expected a number >= 0.0"):
        ExplorationParams(z0=-1.0)
    with pytest.raises(ValueError, match="n0: expected a number > 0.0"):
        parse(ExplorationParams, {"n0": 0})

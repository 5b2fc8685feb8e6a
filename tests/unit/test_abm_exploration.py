"""The exploration term zeta of Eq. 3 and its decay."""
import numpy as np
import pytest

from services.abm.exploration import (Boltzmann, Decay, EpsilonGreedy, Greedy, RandomBonus,
                                      argmax_random_tie, make_exploration)


def rng(seed=0):
    return np.random.Generator(np.random.PCG64(seed))


def test_decays():
    assert Decay("inverse", n0=10)(0) == 1.0
    assert Decay("inverse", n0=10)(10) == 0.5
    assert Decay("inverse", n0=10)(30) == 0.25
    assert Decay("exponential", rate=0.5)(3) == 0.125
    assert Decay("constant")(1000) == 1.0
    with pytest.raises(ValueError):
        Decay("sigmoid")


def test_exploration_scales_decay_with_visits():
    rb = RandomBonus(z0=2.0, n0=10)
    assert [rb.scale(n) for n in (0, 10, 30)] == [2.0, 1.0, 0.5]
    eg = EpsilonGreedy(eps0=0.8, eps_min=0.05, n0=10)
    assert eg.epsilon(0) == 0.8 and eg.epsilon(10) == 0.4 and eg.epsilon(10**6) == 0.05
    bz = Boltzmann(tau0=2.0, tau_min=0.1, n0=10)
    assert bz.temperature(10) == 1.0 and bz.temperature(10**6) == 0.1


def test_random_bonus_explores_less_with_visits():
    q = np.array([-1.0, -1.5, -3.0, -8.0])
    rb, g = RandomBonus(z0=4.0, n0=5), rng(1)
    def non_greedy(n):
        return sum(rb.select(q, n, g) != 0 for _ in range(2000))
    early, late = non_greedy(0), non_greedy(500)
    assert early > 500 and late == 0   # late: scale 0.04 < gap 0.5


def test_epsilon_greedy_explores_less_with_visits():
    q = np.array([-1.0, -5.0, -5.0, -5.0])
    eg, g = EpsilonGreedy(eps0=1.0, n0=50), rng(2)
    early = sum(eg.select(q, 0, g) != 0 for _ in range(4000)) / 4000
    late = sum(eg.select(q, 4950, g) != 0 for _ in range(4000)) / 4000
    assert early == pytest.approx(0.75, abs=0.03)    # eps=1: uniform over 4 actions
    assert late == pytest.approx(0.0075, abs=0.005)  # eps=0.01


def test_boltzmann_probabilities():
    q = np.array([0.0, -np.log(3.0)])
    bz, g = Boltzmann(tau0=1.0, decay="constant"), rng(3)
    p0 = sum(bz.select(q, 0, g) == 0 for _ in range(8000)) / 8000
    assert p0 == pytest.approx(0.75, abs=0.02)


def test_zeta_zero_is_argmax_and_ties_are_random_but_seeded():
    g = Greedy()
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
    for strat in (Greedy(), RandomBonus(z0=10.0), EpsilonGreedy(eps0=1.0), Boltzmann(tau0=5.0)):
        g = rng(4)
        assert {strat.select(q, 0, g, allowed) for _ in range(200)} <= {2, 3}
    assert Greedy().select(q, 0, rng(), allowed) == 2


def test_make_exploration():
    assert isinstance(make_exploration(), RandomBonus)
    rb = make_exploration("random_bonus", z0=3.0, n0=7)
    assert rb.z0 == 3.0 and rb.decay.n0 == 7
    again = make_exploration(rb.config())
    assert isinstance(again, RandomBonus) and again.config() == rb.config()
    assert make_exploration(rb) is rb
    with pytest.raises(ValueError):
        make_exploration("softmaxx")

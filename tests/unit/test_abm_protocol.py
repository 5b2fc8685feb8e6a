"""The Learner protocol, the learners' parameter dataclasses and the registry."""
import dataclasses

import numpy as np
import pytest

from dacs_bus.params import describe, parse, to_plain
from services.abm import LEARNERS, HybridLearner, HybridParams, Learner, Outcome, TDLearner, TDParams, make_learner


def both():
    return [TDLearner(TDParams(), n_actions=625, seed=0), HybridLearner(HybridParams(), n_actions=625, seed=0)]


def test_both_learners_satisfy_the_protocol():
    for L in both():
        assert isinstance(L, Learner)
        assert L.gamma == 0.9
    assert not isinstance(object(), Learner)


@pytest.mark.parametrize("L", both(), ids=["td", "hybrid"])
def test_a_scripted_update_sequence_gives_the_known_q(L):
    # gamma 0.9, eta 0.5, q_init -8 (defaults); the hybrid with eta_power 0 is the
    # paper's fixed-eta rule on tried pairs, and its factored prior starts at q_init
    L.update((0,), 7, (1,), [Outcome(0, -2.0, False)])     # -8 + .5 (0.9*-8 + 8 - 2) = -8.6
    assert L.evaluations(0, (0,))[7] == pytest.approx(-8.6)
    L.update((1,), 3, (2,), [Outcome(0, -1.0, True), Outcome(1, -2.0, False)])
    assert L.evaluations(0, (1,))[3] == pytest.approx(-4.5)           # Eq. 6: -8 + .5 (-1 + 8)
    assert L.evaluations(1, (1,))[3] == pytest.approx(-8.6)           # Eq. 5 on an unvisited w
    L.update((0,), 7, (1,), [Outcome(0, -2.0, False)])     # e = 0.9*-4.5 + 8.6 - 2 = 2.55
    assert L.evaluations(0, (0,))[7] == pytest.approx(-7.325)
    assert L.visits(0, (0,)) == 2 and L.visits(1, (1,)) == 1
    assert L.visited_states(0) == [(0,), (1,)]
    assert L.greedy(0, (1,)) == 3
    L.readapt()
    assert L.visits(0, (0,)) == 0 and L.evaluations(0, (0,))[7] == pytest.approx(-7.325)


def test_params_are_frozen_and_config_is_their_plain_form():
    p = HybridParams(eta_power=1.0, stick=0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.gamma = 0.5
    L = HybridLearner(p, n_actions=625, seed=1)
    assert L.config() == to_plain(p) and L.config()["stick"] == 0.5
    assert TDLearner(TDParams(gamma=1), n_actions=4, seed=0).config()["gamma"] == 1.0   # int -> float
    assert {r["name"] for r in describe(HybridParams)} >= {"gamma", "eta", "eta_min", "stick", "exploration.z0"}


@pytest.mark.parametrize("cls,bad,field", [
    (TDParams, {"gamma": 1.5}, "gamma"),
    (TDParams, {"eta": 0.0}, "eta"),
    (TDParams, {"eta": "fast"}, "eta"),
    (TDParams, {"exploration": "epsilon_greedy"}, "exploration"),   # a table of z0, n0
    (TDParams, {"exploration": {"z0": -1.0}}, r"exploration\.z0"),
    (TDParams, {"exploration": {"eps0": 0.5}}, r"exploration\.eps0"),   # removed: unknown
    (HybridParams, {"eta_min": -0.1}, "eta_min"),
    (HybridParams, {"eta_power": -1.0}, "eta_power"),
    (HybridParams, {"eta_f": 0.5}, "eta_f"),           # removed
    (HybridParams, {"count": "updates"}, "count"),       # removed
    (HybridParams, {"stick": -0.5}, "stick"),
    (HybridParams, {"bonus": 1.0}, "bonus"),          # removed: an unknown parameter
    (TDParams, {"method": "dyna"}, "method"),
])
def test_params_reject_bad_values_naming_the_field(cls, bad, field):
    with pytest.raises(ValueError, match=rf"^learner\.{field}:"):
        parse(cls, bad, prefix="learner.")
    if field not in ("bonus", "method", "eta_f", "count", r"exploration\.eps0"):
        with pytest.raises(ValueError, match=rf"^{field}:"):
            cls(**bad)                                 # built directly: checked the same


def test_make_learner():
    L = make_learner("hybrid", {"gamma": 0.95, "stick": 0.5}, n_actions=625, seed=3, allowed_fn=None)
    assert isinstance(L, HybridLearner) and L.params == HybridParams(gamma=0.95, stick=0.5) and L.seed == 3
    T = make_learner("td", TDParams(eta=0.25), n_actions=8, seed=0, allowed_fn=lambda s: [0, 1])
    assert isinstance(T, TDLearner) and T.params.eta == 0.25 and T.act(0, (0,)) in (0, 1)
    assert set(LEARNERS) == {"td", "hybrid"}
    with pytest.raises(ValueError, match=r"learner_kind: expected one of \['hybrid', 'td'\], got 'plan'"):
        make_learner("plan", {}, n_actions=625, seed=0, allowed_fn=None)
    with pytest.raises(ValueError, match=r"^learner\.gamma: expected a number in \[0.0, 1.0\], got 2"):
        make_learner("td", {"gamma": 2}, n_actions=4, seed=0, allowed_fn=None)
    with pytest.raises(ValueError, match=r"^learner\.stick: unknown parameter"):
        make_learner("td", {"stick": 0.5}, n_actions=4, seed=0, allowed_fn=None)   # a hybrid option


def test_state_dict_carries_the_params():
    L = make_learner("hybrid", {"eta_power": 1.0, "eta_min": 0.1}, n_actions=625, seed=2, allowed_fn=None)
    L.update((0,), 7, (1,), [Outcome(0, -2.0, False)])
    d = L.state_dict()
    assert d["config"] == to_plain(L.params) and d["seed"] == 2 and d["n_actions"] == 625
    M = make_learner("hybrid", d["config"], n_actions=625, seed=2, allowed_fn=None)
    M.load_state_dict(d)
    assert np.array_equal(M.evaluations(0, (0,)), L.evaluations(0, (0,)))
    with pytest.raises(ValueError, match="eta_min"):
        make_learner("hybrid", {"eta_power": 1.0}, n_actions=625, seed=2, allowed_fn=None).load_state_dict(d)

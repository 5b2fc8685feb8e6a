"""HybridLearner: equations on a hand-computed update, state round trip, toy cycle."""
import msgpack
import numpy as np
import pytest

from services.abm.actions import encode_action
from services.abm.hybrid import HybridLearner


def test_first_update_uses_factored_prior_then_joint():
    L = HybridLearner(gamma=0.9, eta=0.5, q_init=-8.0, seed=0)
    s, w = (0,), (1,)
    u = encode_action((1, 2, 3, 4))
    # untried everywhere: S = q_init; not achieved: target = r + gamma * q_init
    e = L.update_parts(0, s, u, w, r_e=-1.0, r_s=0.0, r_g=-1.0, goal_achieved=False)
    target = -2.0 + 0.9 * -8.0                        # -9.2
    assert e == pytest.approx(target - -8.0)          # Eq. 4 with S(s,u) = F = -8
    q = L.evaluations(0, s)
    assert q[u] == pytest.approx(-8.0 + 0.5 * (target + 8.0))     # Eqs. 7-8: -8.6
    # factored: each leg term moved by eta_f * e_f / 4 -> an untried action sharing
    # legs 0 and 1 with u moved by half of that
    df = 0.5 * (target + 8.0) / 4
    u2 = encode_action((1, 2, 0, 0))
    assert q[u2] == pytest.approx(-8.0 + 2 * df)
    assert L.tried(0, s)[u] == 1 and L.tried(0, s)[u2] == 0
    # goal achieved: Q_virtual = 0 (Eq. 6), second update of the pair, fixed eta
    e2 = L.update_parts(0, s, u, w, -1.0, 0.0, 0.0, True)
    assert e2 == pytest.approx(-1.0 - q[u])
    assert L.evaluations(0, s)[u] == pytest.approx(q[u] + 0.5 * e2)


def test_decaying_eta_is_running_mean():
    L = HybridLearner(eta=1.0, eta_power=1.0, eta_min=0.0, q_init=-8.0, seed=0)
    for r in (-1.0, -3.0, -2.0):
        L.update_parts(0, (0,), 7, (1,), r, 0.0, 0.0, True)
    assert L.evaluations(0, (0,))[7] == pytest.approx(-2.0)


def test_update_shared_counts_and_max_over_allowed():
    allowed = lambda s: np.array([0, 1, 2])
    L = HybridLearner(seed=0, allowed_fn=allowed, count="commanded", q_init=-8.0)
    L.update_parts(1, (5,), 2, (6,), 0.0, 0.0, 0.0, True)             # Q^1[(5,),2] = -8 + .5*8 = -4
    errs = L.update_shared((4,), 0, (5,), -1.0, 0.0, {0: True, 1: False}, commanded=0)
    assert errs[1] == pytest.approx(-2.0 + 0.9 * -4.0 - -8.0)        # Eq. 5 max over allowed of (5,)
    assert L.visits(0, (4,)) == 1 and L.visits(1, (4,)) == 0


def _drive(L, n, start=0):
    s = start
    for _ in range(n):
        u = L.act(0, (s,))
        w = (s + 1) % 3 if u % 5 == 1 else s
        L.update_parts(0, (s,), u, (w,), -1.0, 0.0, 0.0 if w == 0 and s == 2 else -1.0, w == 0 and s == 2)
        s = w
    return s


def test_state_dict_round_trip_continues_identically():
    kw = dict(seed=3, eta_power=0.5, eta_min=0.05, stick=0.3, count="transitions")
    a = HybridLearner(**kw)
    s = _drive(a, 200)
    wire = msgpack.packb(a.state_dict())
    b = HybridLearner(**kw)
    b.load_state_dict(msgpack.unpackb(wire))
    seq_a = [a.act(0, (i % 3,)) for i in range(50)]
    seq_b = [b.act(0, (i % 3,)) for i in range(50)]
    assert seq_a == seq_b
    assert _drive(a, 100, s) == _drive(b, 100, s)
    np.testing.assert_array_equal(a.evaluations(0, (1,)), b.evaluations(0, (1,)))
    with pytest.raises(ValueError):
        HybridLearner(seed=4).load_state_dict(a.state_dict())


def test_toy_cycle_solved():
    # 3-state ring: leg0 command 1 advances, anything else stays; goal = the wrap 2 -> 0
    L = HybridLearner(seed=1, eta_power=1.0, eta_min=0.05, stick=0.2)
    _drive(L, 3000)
    for s in range(3):
        assert L.greedy(0, (s,)) % 5 == 1


def test_options_off_by_default_and_round_trip_with_replay():
    base = HybridLearner(seed=2)
    assert base.bonus == 0.0 and base.replay == 0 and base.untried_floor is None
    kw = dict(seed=5, bonus=2.0, replay=5, replay_size=50, untried_floor=-6.0)
    a = HybridLearner(**kw)
    s = _drive(a, 150)
    assert len(a._buf) == 50
    b = HybridLearner(**kw)
    b.load_state_dict(msgpack.unpackb(msgpack.packb(a.state_dict())))
    assert _drive(a, 60, s) == _drive(b, 60, s)
    np.testing.assert_array_equal(a.evaluations(0, (2,)), b.evaluations(0, (2,)))


def test_untried_floor_and_bonus():
    L = HybridLearner(seed=0, q_init=-8.0, untried_floor=-3.0, bonus=1.0)
    L.update_parts(0, (0,), 7, (1,), -10.0, 0.0, -1.0, False)     # drags the factored prior down
    q = L.evaluations(0, (0,))
    assert q[8] == pytest.approx(-3.0)              # untried: max(F, floor)
    assert q[7] < -3.0                               # tried: its joint value


def test_readapt_restarts_schedules_keeps_evaluations():
    L = HybridLearner(eta=1.0, eta_power=1.0, eta_min=0.0, q_init=-8.0, seed=0)
    for r in (-1.0, -3.0, -2.0):
        L.update_parts(0, (0,), 7, (1,), r, 0.0, 0.0, True)
    before = L.evaluations(0, (0,)).copy()
    assert L.tried(0, (0,))[7] == 3 and L.visits(0, (0,)) == 3
    L.readapt()
    assert (L.evaluations(0, (0,)) == before).all()
    assert L.tried(0, (0,))[7] == 0 and L.visits(0, (0,)) == 0
    L.update_parts(0, (0,), 7, (1,), -6.0, 0.0, 0.0, True)   # full step again: eta / (1 + 0)
    assert L.evaluations(0, (0,))[7] == pytest.approx(-6.0)


def test_goal_gamma_discounts_past_a_performed_step():
    # Eq. 6 (goal_gamma 0): a performed step ends the episode; goal_gamma > 0 adds the
    # discounted value of the pose the step left the robot in
    for gg, expect in ((0.0, -1.0), (0.5, -1.0 + 0.5 * -8.0)):
        L = HybridLearner(gamma=0.9, eta=1.0, q_init=-8.0, goal_gamma=gg, seed=0)
        L.update_parts(0, (0,), 3, (1,), r_e=-1.0, r_s=0.0, r_g=0.0, goal_achieved=True)
        assert L.evaluations(0, (0,))[3] == pytest.approx(expect)
    with pytest.raises(ValueError, match="goal_gamma"):
        HybridLearner(goal_gamma=1.5)
    old = HybridLearner(seed=0).state_dict()
    del old["config"]["goal_gamma"]  # a checkpoint from before the option loads
    HybridLearner(seed=0).load_state_dict(old)

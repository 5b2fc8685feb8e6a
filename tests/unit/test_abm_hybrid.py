"""HybridLearner: equations on a hand-computed update, state round trip, toy cycle."""
import msgpack
import numpy as np
import pytest

from services.abm.actions import encode_action
from services.abm.hybrid import HybridLearner, HybridParams
from services.abm.protocol import Outcome


def hybrid(seed=0, allowed_fn=None, **kw):
    return HybridLearner(HybridParams(**kw), n_actions=625, seed=seed, allowed_fn=allowed_fn)


def upd(L, c, s, u, r_t, w, performed):
    """One transition judged for one command (the commanded one)."""
    L.update(s, u, w, [Outcome(c, r_t, performed)])


def test_first_update_uses_factored_prior_then_joint():
    L = hybrid(gamma=0.9, eta=0.5, q_init=-8.0)
    s, w = (0,), (1,)
    u = encode_action((1, 2, 3, 4))
    # untried everywhere: S = q_init; not achieved: target = r + gamma * q_init
    upd(L, 0, s, u, -2.0, w, False)                   # r_t = r_e + r_g = -1 - 1
    target = -2.0 + 0.9 * -8.0                        # -9.2; Eq. 4 with S(s,u) = F = -8
    q = L.evaluations(0, s)
    assert q[u] == pytest.approx(-8.0 + 0.5 * (target + 8.0))     # Eqs. 7-8: -8.6
    # factored: each leg term moved by eta * e_f / 4 -> an untried action sharing
    # legs 0 and 1 with u moved by half of that
    df = 0.5 * (target + 8.0) / 4
    u2 = encode_action((1, 2, 0, 0))
    assert q[u2] == pytest.approx(-8.0 + 2 * df)
    assert L.tried(0, s)[u] == 1 and L.tried(0, s)[u2] == 0
    # goal achieved: Q_virtual = 0 (Eq. 6), second update of the pair, fixed eta
    upd(L, 0, s, u, -1.0, w, True)
    e2 = -1.0 - q[u]
    assert L.evaluations(0, s)[u] == pytest.approx(q[u] + 0.5 * e2)


def test_decaying_eta_is_running_mean():
    L = hybrid(eta=1.0, eta_power=1.0, eta_min=0.0, q_init=-8.0)
    for r in (-1.0, -3.0, -2.0):
        upd(L, 0, (0,), 7, r, (1,), True)
    assert L.evaluations(0, (0,))[7] == pytest.approx(-2.0)


def test_every_judged_command_counts_and_max_over_allowed():
    allowed = lambda s: np.array([0, 1, 2])
    L = hybrid(allowed_fn=allowed, q_init=-8.0)
    upd(L, 1, (5,), 2, 0.0, (6,), True)                               # Q^1[(5,),2] = -8 + .5*8 = -4
    L.update((4,), 0, (5,), [Outcome(0, -1.0, True), Outcome(1, -2.0, False)])
    e1 = -2.0 + 0.9 * -4.0 - -8.0                                      # Eq. 5 max over allowed of (5,)
    assert L.evaluations(1, (4,))[0] == pytest.approx(-8.0 + 0.5 * e1)
    assert L.visits(0, (4,)) == 1 and L.visits(1, (4,)) == 1


def _drive(L, n, start=0):
    s = start
    for _ in range(n):
        u = L.act(0, (s,))
        w = (s + 1) % 3 if u % 5 == 1 else s
        ach = w == 0 and s == 2
        upd(L, 0, (s,), u, -1.0 + (0.0 if ach else -1.0), (w,), ach)
        s = w
    return s


def test_state_dict_round_trip_continues_identically():
    kw = dict(seed=3, eta_power=0.5, eta_min=0.05, stick=0.3, exploration={"z0": 2.0, "n0": 5.0})
    a = hybrid(**kw)
    s = _drive(a, 200)
    wire = msgpack.packb(a.state_dict())
    b = hybrid(**kw)
    b.load_state_dict(msgpack.unpackb(wire))
    seq_a = [a.act(0, (i % 3,)) for i in range(50)]
    seq_b = [b.act(0, (i % 3,)) for i in range(50)]
    assert seq_a == seq_b
    assert _drive(a, 100, s) == _drive(b, 100, s)
    np.testing.assert_array_equal(a.evaluations(0, (1,)), b.evaluations(0, (1,)))
    with pytest.raises(ValueError):
        hybrid(seed=4).load_state_dict(a.state_dict())


def test_toy_cycle_solved():
    # 3-state ring: leg0 command 1 advances, anything else stays; goal = the wrap 2 -> 0
    L = hybrid(seed=1, eta_power=1.0, eta_min=0.05, stick=0.2)
    _drive(L, 3000)
    for s in range(3):
        assert L.greedy(0, (s,)) % 5 == 1


def test_readapt_restarts_schedules_keeps_evaluations():
    L = hybrid(eta=1.0, eta_power=1.0, eta_min=0.0, q_init=-8.0)
    for r in (-1.0, -3.0, -2.0):
        upd(L, 0, (0,), 7, r, (1,), True)
    before = L.evaluations(0, (0,)).copy()
    assert L.tried(0, (0,))[7] == 3 and L.visits(0, (0,)) == 3
    L.readapt()
    assert (L.evaluations(0, (0,)) == before).all()
    assert L.tried(0, (0,))[7] == 0 and L.visits(0, (0,)) == 0
    upd(L, 0, (0,), 7, -6.0, (1,), True)     # full step again: eta / (1 + 0)
    assert L.evaluations(0, (0,))[7] == pytest.approx(-6.0)


def test_eq6_a_performed_step_ends_the_episode():
    # Q_virtual = 0 after a performed step, whatever the next state is worth
    L = hybrid(gamma=0.9, eta=1.0, q_init=-8.0)
    upd(L, 0, (0,), 3, -1.0, (1,), True)
    assert L.evaluations(0, (0,))[3] == pytest.approx(-1.0)
    upd(L, 0, (0,), 4, -1.0, (1,), False)
    assert L.evaluations(0, (0,))[4] == pytest.approx(-1.0 + 0.9 * -8.0)


def test_needs_625_actions():
    with pytest.raises(ValueError, match="625"):
        HybridLearner(HybridParams(), n_actions=81, seed=0)

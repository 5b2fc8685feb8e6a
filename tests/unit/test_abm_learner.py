"""TDLearner: Eqs. 3-9 pinned to hand-computed numbers; storage; introspection;
exact continuation after a state_dict round trip."""
import msgpack
import numpy as np
import pytest

from services.abm.learner import TDLearner, TDParams
from services.abm.protocol import Outcome
from services.abm.toy import RingTask

A, B, C = (0, 1), (1, 1), (1, 0)


def td(n_actions=4, seed=0, allowed_fn=None, **kw):
    return TDLearner(TDParams(**kw), n_actions=n_actions, seed=seed, allowed_fn=allowed_fn)


def greedy_learner(**kw):
    return td(exploration={"z0": 0.0}, **kw)


def upd(L, c, s, u, r_t, w, performed):
    """One transition judged for one command."""
    L.update(s, u, w, [Outcome(c, r_t, performed)])


def test_eq4_eq5_eq7_8_not_achieved_unvisited_next_state():
    L = greedy_learner()
    # Q_virtual = max_u Q[B,u] = q_init = -8 (Eq. 5); e = 0.9*-8 - (-8) + (-2) = -1.2
    upd(L, 0, A, 2, -2.0, B, False)
    assert L.evaluations(0, A) == pytest.approx([-8, -8, -8 + 0.5 * -1.2, -8])   # Eqs. 7-8


def test_eq6_goal_achieved_virtual_value_zero():
    L = greedy_learner()
    upd(L, 0, B, 1, -1.0, C, True)            # e = 0.9*0 - (-8) + (-1) = 7
    assert L.evaluations(0, B)[1] == pytest.approx(-8 + 0.5 * 7.0)


def test_eq4_eq5_uses_best_evaluation_of_next_state():
    L = greedy_learner()
    upd(L, 0, A, 2, -2.0, B, False)           # Q[A,2] = -8.6
    upd(L, 0, B, 1, -1.0, C, True)            # Q[B,1] = -4.5, max_u Q[B,u] = -4.5
    upd(L, 0, A, 2, -2.0, B, False)           # e = 0.9*-4.5 + 8.6 - 2 = 2.55
    assert L.evaluations(0, A)[2] == pytest.approx(-8.6 + 0.5 * 2.55)
    assert L.value(0, B) == pytest.approx(-4.5)


def test_eq4_self_loop_and_custom_gamma_eta_qinit():
    L = td(3, gamma=0.5, eta=0.25, q_init=-2.0, exploration={"z0": 0.0})
    upd(L, "c", A, 0, -1.0, A, False)         # e = 0.5*-2 - (-2) - 1 = 0
    assert L.evaluations("c", A)[0] == pytest.approx(-2.0)
    upd(L, "c", A, 1, -3.0, A, False)         # e = 0.5*-2 + 2 - 3 = -2 -> Q = -2.5
    assert L.evaluations("c", A)[1] == pytest.approx(-2.5)


def test_eq9_one_evaluation_function_per_command():
    L = greedy_learner()
    upd(L, 0, A, 2, -2.0, B, False)
    assert np.all(L.evaluations(1, A) == -8.0)
    assert L.visits(0, A) == 1 and L.visits(1, A) == 0
    assert L.visited_states(0) == [A] and L.visited_states(1) == []


def test_eq3_zeta_zero_argmax_and_seeded_tie_break():
    L = greedy_learner()
    upd(L, 0, A, 3, -1.0, B, True)            # Q[A,3] = -4.5: the unique best
    assert all(L.act(0, A) == 3 for _ in range(20))
    # unvisited state: all tied at q_init, ties broken by the seeded RNG
    L1, L2 = greedy_learner(seed=5), greedy_learner(seed=5)
    seq1 = [L1.act(0, ("s", i)) for i in range(60)]
    seq2 = [L2.act(0, ("s", i)) for i in range(60)]
    assert seq1 == seq2 and set(seq1) == {0, 1, 2, 3}
    seq3 = [greedy_learner(seed=6).act(0, ("s", i)) for i in range(60)]
    assert seq3 != seq1


def test_act_afresh_explores_as_in_an_unvisited_state():
    L = td(seed=0, q_init=-1.5)                 # the others 0.5 behind: within the first bonus
    for _ in range(5000):
        upd(L, 0, A, 3, -1.0, B, True)
    assert _others_chosen(L) == 0.0
    assert _others_chosen_afresh(L) > 0.1 and L.visits(0, A) == 5000


def _others_chosen_afresh(L, n=2000):
    return sum(L.act(0, A, afresh=True) != 3 for _ in range(n)) / n


def test_act_allowed_mask_and_list():
    L = greedy_learner()
    upd(L, 0, A, 3, -1.0, B, True)            # action 3 best, but not allowed
    assert L.act(0, A, allowed=[0, 2]) in (0, 2)
    assert L.act(0, A, allowed=np.array([False, True, False, False])) == 1
    assert L.greedy(0, A) == 3 and L.greedy(0, A, allowed=[1]) == 1
    with pytest.raises(ValueError):
        L.act(0, A, allowed=[7])


def test_allowed_fn_restricts_act_and_max_of_eq5():
    # only action 0 is allowed in B; Q[B,0] = -10 while the (never allowed) others stay -8
    L = td(3, exploration={"z0": 0.0}, allowed_fn=lambda s: [0] if s == B else [0, 1, 2])
    upd(L, 0, B, 0, -10.0, C, True)            # Q[B,0] = -8 + 0.5*(-10+8) = -9
    assert L.act(0, B) == 0
    upd(L, 0, A, 1, -1.0, B, False)            # Q_virtual = -9, not -8
    assert L.evaluations(0, A)[1] == pytest.approx(-8 + 0.5 * (0.9 * -9 + 8 - 1))


def test_forget_allowed_rereads_allowed_fn():
    only = [[0]]
    L = td(3, exploration={"z0": 0.0}, allowed_fn=lambda s: only[0])
    assert L.act(0, A) == 0
    only[0] = [2]
    assert L.act(0, A) == 0                    # cached
    L.forget_allowed()
    assert L.act(0, A) == 2


def test_update_takes_r_t_as_summed_by_the_caller():
    L = greedy_learner()
    r_t = -1.0 + 2.0 * -1.0 + 0.5 * -4.0       # Eq. 1 with weights (1, 2, 0.5), the ABM's sum
    upd(L, 0, A, 1, r_t, B, False)
    assert L.evaluations(0, A)[1] == pytest.approx(-8 + 0.5 * (0.9 * -8 + 8 + r_t))


def test_update_judges_every_command_of_the_outcomes():
    L = greedy_learner()
    L.update(A, 2, B, [Outcome(0, -1.0, True), Outcome(1, -2.0, False), Outcome(2, -2.0, False)])
    assert L.evaluations(0, A)[2] == pytest.approx(-8 + 0.5 * (0 + 8 - 1))          # Eq. 6
    assert L.evaluations(1, A)[2] == pytest.approx(-8 + 0.5 * (0.9 * -8 + 8 - 2))   # Eq. 5
    assert {0, 1, 2} == set(L.commands())
    assert L.visits(0, A) == L.visits(1, A) == L.visits(2, A) == 1
    L.update(A, 2, B, [(3, -6.0, False)])     # plain tuples do too
    assert L.evaluations(3, A)[2] == pytest.approx(-8 + 0.5 * (0.9 * -8 + 8 - 6))


def test_sparse_rows_created_on_first_visit_and_grow():
    L = td(625)
    for i in range(40):
        L.act(0, (i, i))
    assert len(L.visited_states(0)) == 40
    assert L.evaluations(0, (999,)).shape == (625,)          # unvisited: not created
    assert len(L.visited_states(0)) == 40
    assert np.all(L.evaluations(0, (3, 3)) == -8.0)


def test_numpy_keys_are_normalised():
    L = greedy_learner()
    L.update(tuple(np.array([0, 1])), np.int64(2), np.array([1, 1]), [Outcome(np.int64(0), -2.0, False)])
    assert L.evaluations(0, (0, 1))[2] == pytest.approx(-8.6)
    msgpack.packb(L.state_dict(), use_bin_type=True)


def test_policy_table():
    L = greedy_learner()
    upd(L, 0, A, 3, -1.0, B, True)
    upd(L, 0, B, 1, -2.0, A, False)           # e = 0.9*-4.5 + 8 - 2 = 1.95
    L.act(0, C)                               # visited, never adapted
    t = L.policy_table(0)
    assert set(t) == {A, B, C}
    assert t[A].action == 3 and t[A].value == pytest.approx(-4.5) and t[A].visits == 1
    assert t[B].action == 1 and t[B].value == pytest.approx(-7.025)
    assert t[C].action == 0 and t[C].value == -8.0 and t[C].visits == 0  # lowest index of ties
    assert L.policy_table(9) == {}


def test_introspection_does_not_touch_rng():
    L = td()
    upd(L, 0, A, 1, -1.0, B, True)
    before = L.rng.bit_generator.state
    L.greedy(0, A), L.policy_table(0), L.evaluations(0, A), L.value(0, B)
    assert L.rng.bit_generator.state == before


def test_invalid_action_and_n_actions():
    with pytest.raises(ValueError):
        upd(greedy_learner(), 0, A, 4, -1.0, B, False)
    with pytest.raises(ValueError):
        td(0)


# ---- state_dict round trip --------------------------------------------------
def drive(task, L, s, ticks, shared):
    trace = []
    for _ in range(ticks):
        c = 0 if (len(trace) // 50) % 2 == 0 else 1
        u = L.act(c, (s,))
        w = task.step(s, u)
        ach = task.achieved(s, w)
        judged = (0, 1) if shared else (c,)
        L.update((s,), u, (w,), [Outcome(cc, -1.0 + (0.0 if ach[cc] else -1.0), ach[cc]) for cc in judged])
        trace.append(u)
        s = w
    return trace, s


def same_learned_state(L1, L2):
    for c in set(L1.commands()) | set(L2.commands()):
        assert L1.visited_states(c) == L2.visited_states(c)
        for s in L1.visited_states(c):
            assert np.array_equal(L1.evaluations(c, s), L2.evaluations(c, s))
            assert L1.visits(c, s) == L2.visits(c, s)


@pytest.mark.parametrize("kw,shared", [
    ({}, False),
    ({"exploration": {"z0": 3.0, "n0": 20.0}}, True),
    ({"q_init": 0.0, "trace_decay": 0.5}, True),
])
def test_state_dict_round_trip_continues_identically(kw, shared):
    task = RingTask(6, 8, goal="step", slip=0.1, seed=3)
    L = td(8, seed=11, **kw)
    _, s = drive(task, L, 0, 300, shared)
    blob = msgpack.packb(L.state_dict(), use_bin_type=True)
    task_rng_state = task.rng.bit_generator.state

    ref_trace, _ = drive(task, L, s, 300, shared)               # never stopped
    task.rng.bit_generator.state = task_rng_state
    L2 = TDLearner.from_state_dict(msgpack.unpackb(blob, raw=False, strict_map_key=False))
    trace2, _ = drive(task, L2, s, 300, shared)                 # restored
    assert trace2 == ref_trace
    same_learned_state(L, L2)
    assert L.state_dict() == L2.state_dict()

    L3 = td(8, seed=999, **kw)                                  # load into an existing learner
    with pytest.raises(ValueError, match="seed"):
        L3.load_state_dict(msgpack.unpackb(blob, raw=False, strict_map_key=False))
    L3.load_state_dict(msgpack.unpackb(blob, raw=False, strict_map_key=False), strict=False)
    task.rng.bit_generator.state = task_rng_state
    assert drive(task, L3, s, 300, shared)[0] == ref_trace


def test_load_rejects_foreign_state():
    with pytest.raises(ValueError):
        greedy_learner().load_state_dict({"format": "something else", "version": 1})
    d = td().state_dict()
    with pytest.raises(ValueError, match="n_actions"):
        td(5).load_state_dict(d, strict=False)
    with pytest.raises(ValueError, match="gamma"):
        td(gamma=0.5).load_state_dict(d)


def _others_chosen(L, n=2000):
    return sum(L.act(0, A) != 3 for _ in range(n)) / n


def test_exploration_decays_with_adaptation_count():
    """The bonus U(0, z0 / (1 + n / n0)) lets actions within its scale of the best
    compete: action 3 leads by 0.25 after one update, and by the visits' decay its lead
    decides alone."""
    L = td(seed=0, q_init=-1.5)
    upd(L, 0, A, 3, -1.0, B, True)
    assert L.exploration.scale(L.visits(0, A)) == pytest.approx(1 / 1.1)
    early = _others_chosen(L)
    for _ in range(5000):
        upd(L, 0, A, 3, -1.0, B, True)
    assert L.visits(0, A) == 5001 and L.evaluations(0, A)[3] == pytest.approx(-1.0)
    assert early > 0.3 and _others_chosen(L) == 0.0


def test_readapt_restarts_exploration_keeps_evaluations():
    L = td(seed=0, q_init=-1.5)
    for _ in range(5000):
        upd(L, 0, A, 3, -1.0, B, True)
    before = L.evaluations(0, A)
    assert _others_chosen(L) == 0.0
    L.readapt()
    assert L.visits(0, A) == 0 and (L.evaluations(0, A) == before).all()
    assert _others_chosen(L) > 0.1   # the bonus back at z0: a lead of 0.5 is within it


def test_eligibility_traces_carry_a_goal_back_along_the_path_and_end_there():
    """A corridor A -> B -> C -> goal walked once: TD(0) moves only the last pair toward
    the goal; with traces (lambda 1, gamma 1, eta 1) each pair on the path gets the
    return that followed it (Monte Carlo), and a performed command clears the traces."""
    def walk(lam):
        L = greedy_learner(eta=1.0, gamma=1.0, q_init=0.0, trace_decay=lam)
        upd(L, 0, "A", 0, -1.0, "B", False)
        upd(L, 0, "B", 0, -1.0, "C", False)
        upd(L, 0, "C", 0, -1.0, "D", True)
        return L, [float(L.evaluations(0, s)[0]) for s in "ABC"]

    assert walk(0.0)[1] == [-1.0, -1.0, -1.0]
    L, q = walk(1.0)
    assert q == [-3.0, -2.0, -1.0]
    assert L._traces[0] == {}
    upd(L, 0, "A", 1, -5.0, "B", False)  # a new episode: nothing before it moves
    assert float(L.evaluations(0, "C")[0]) == -1.0
    blob = msgpack.unpackb(msgpack.packb(L.state_dict(), use_bin_type=True), raw=False, strict_map_key=False)
    again = TDLearner.from_state_dict(blob)
    for x in (L, again):
        upd(x, 0, "B", 1, -1.0, "C", True)
    assert np.array_equal(again.evaluations(0, "A"), L.evaluations(0, "A"))  # the traces were saved
    with pytest.raises(ValueError, match="trace_decay"):
        L.track_learned()


def test_a_state_saved_before_the_traces_loads_with_none():
    L = greedy_learner()
    upd(L, 0, A, 1, -2.0, B, False)
    d = L.state_dict()
    del d["config"]["trace_decay"], d["traces"]
    old = greedy_learner()
    old.load_state_dict(d)  # strict: the missing parameters are taken as their defaults
    assert np.array_equal(old.evaluations(0, A), L.evaluations(0, A))


def test_a_state_saved_with_the_exploration_by_name_loads_as_its_table():
    L = td(seed=0)
    upd(L, 0, A, 3, -1.0, B, True)
    d = L.state_dict()
    old = {k: v for k, v in d["config"].items() if k != "exploration"}
    d["config"] = {**old, "exploration": "random_bonus", "exploration_params": {"n0": 10.0}}
    again = td(seed=0)
    again.load_state_dict(d)
    assert np.array_equal(again.evaluations(0, A), L.evaluations(0, A))
    d["config"] = {**old, "exploration": "epsilon_greedy", "exploration_params": {}}
    with pytest.raises(ValueError, match="exploration"):
        td(seed=0).load_state_dict(d)

"""SharedModel and the "dyna" method: planning backups are Eqs. 4-8 on remembered
transitions; transitions and r_e/r_s are shared across commands, goals are not."""
import msgpack
import pytest

from services.abm.learner import TDLearner
from services.abm.model import SharedModel

A, B, C = (0, 1), (1, 1), (1, 0)


def test_model_forget_last_seen_counts_and_between():
    for forget, expect in ((1.0, {C: 1.0}), (0.0, {B: 0.5, C: 0.5}), (0.5, {B: 1 / 3, C: 2 / 3})):
        m = SharedModel(forget=forget)
        m.observe(A, 0, B, r_e=-1.0, r_s=0.0)
        m.observe(A, 0, C, r_e=-2.0, r_s=-4.0)
        assert m.transition_probs(A, 0) == pytest.approx(expect)


def test_model_reward_means_and_per_command_judgements():
    m = SharedModel(forget=0.0)
    m.observe(A, 0, B, -1.0, 0.0)
    m.judge("fwd", A, 0, B, 0.0, True)
    m.observe(A, 0, B, -3.0, -4.0)           # second visit: judged by nobody
    (p, w, known, r_e, r_s, r_c, p_ach, full), = m.outcomes("fwd", A, 0)
    assert (p, w, known, full) == (2.0, B, True, False)
    assert (r_e, r_s, r_c, p_ach) == pytest.approx((-2.0, -2.0, 0.0, 1.0))
    assert list(m.outcomes("back", A, 0)) == []     # never judged for "back": unusable
    assert list(m.predecessors(B)) == [(A, 0, 1.0)]
    m.judge("back", A, 0, B, -1.0, False)
    assert m.p_achieved("back", A, 0, B) == 0.0


def test_model_state_dict_round_trip():
    m = SharedModel(forget=0.25)
    for i in range(20):
        m.observe(A, i % 3, (i % 4,), -1.0, 0.0)
        m.judge(i % 2, A, i % 3, (i % 4,), -1.0, i % 5 == 0)
    blob = msgpack.packb(m.state_dict(), use_bin_type=True)
    m2 = SharedModel()
    m2.load_state_dict(msgpack.unpackb(blob, raw=False, strict_map_key=False))
    assert m2.state_dict() == m.state_dict()
    assert m2.transition_probs(A, 1) == m.transition_probs(A, 1)


def test_prioritized_sweeping_hand_computed():
    """Chain A -0-> B -0-> C, goal on B->C; 3 planning backups per real step."""
    L = TDLearner(4, exploration="greedy", method="dyna", planning_steps=3)
    L.update_parts(0, A, 0, B, -1.0, 0.0, -1.0, False)
    # real: Q[A,0] = -8.6; model target -2 + 0.9*-8 = -9.2, three half-steps toward it
    assert L.evaluations(0, A)[0] == pytest.approx(-9.125)
    L.update_parts(0, B, 0, C, -1.0, 0.0, 0.0, True)
    # real: Q[B,0] = -4.5 (Eq. 6); planning: (B,0) -> -2.75, then (A,0) twice toward
    # -2 + 0.9*-2.75 = -4.475: -9.125 -> -6.8 -> -5.6375
    assert L.evaluations(0, B)[0] == pytest.approx(-2.75)
    assert L.evaluations(0, A)[0] == pytest.approx(-5.6375)
    assert L.planning_backups == 6
    td = TDLearner(4, exploration="greedy")
    td.update_parts(0, A, 0, B, -1.0, 0.0, -1.0, False)
    td.update_parts(0, B, 0, C, -1.0, 0.0, 0.0, True)
    assert td.evaluations(0, A)[0] == pytest.approx(-8.6)   # plain TD has not propagated


def test_random_planning_backs_up_remembered_transitions():
    L = TDLearner(4, exploration="greedy", method="dyna", planning="random", planning_steps=50)
    L.update_parts(0, A, 0, B, -1.0, 0.0, -1.0, False)
    L.update_parts(0, B, 0, C, -1.0, 0.0, 0.0, True)
    # 50 backups over {(A,0),(B,0)} drive both to the model's fixed point
    assert L.evaluations(0, B)[0] == pytest.approx(-1.0, abs=1e-3)
    assert L.evaluations(0, A)[0] == pytest.approx(-2.0 + 0.9 * -1.0, abs=1e-2)


def test_plain_update_records_full_reward():
    L = TDLearner(4, exploration="greedy", method="dyna", planning_steps=20)
    L.update(0, A, 0, -3.0, B, True)
    assert L.evaluations(0, A)[0] == pytest.approx(-3.0, abs=2e-3)   # planning -> r_t (to threshold)


def test_shared_model_reuses_transitions_not_goals():
    """(A,0)->B seen under command 1 only; command 0 judged it earlier: command 0 plans
    with the shared transition but its own goal judgement."""
    L = TDLearner(4, exploration="greedy", method="dyna", planning_steps=0)
    L.update_parts(0, A, 0, B, -1.0, 0.0, 0.0, True)        # goal for command 0
    L.update_parts(1, A, 0, B, -1.0, 0.0, -1.0, False)      # not a goal for command 1
    assert L._target(0, A, 0) == pytest.approx(-1.0)        # Eq. 6 for command 0
    assert L._target(1, A, 0) == pytest.approx(-2.0 + 0.9 * -8.0)   # Eq. 5 for command 1
    assert L._target(2, A, 0) is None                       # never judged for 2


def test_update_shared_with_dyna_learns_all_commands():
    L = TDLearner(4, exploration="greedy", method="dyna", planning_steps=30)
    for _ in range(3):
        L.update_shared(A, 0, B, -1.0, 0.0, {"fwd": False, "back": False})
        L.update_shared(B, 0, C, -1.0, 0.0, {"fwd": True, "back": False})
    assert L.evaluations("fwd", B)[0] == pytest.approx(-1.0, abs=1e-3)
    assert L.evaluations("fwd", A)[0] == pytest.approx(-2.9, abs=1e-2)
    assert L.evaluations("back", B)[0] < -8.0                # "back" was never achieved


def test_model_forget_tracks_a_changed_world():
    L = TDLearner(2, exploration="greedy", method="dyna", model_forget=1.0, planning_steps=20)
    for _ in range(5):
        L.update_parts(0, A, 0, B, -1.0, 0.0, 0.0, True)
    for _ in range(5):                                       # malfunction: no longer a goal
        L.update_parts(0, A, 0, A, -2.0, 0.0, -1.0, False)
    assert L.model.transition_probs(A, 0) == {A: 1.0}
    assert L.evaluations(0, A)[0] < -9.0

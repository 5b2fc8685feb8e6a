"""PlanningLearner: posture model predicts untried successors; planning; round trip."""
import msgpack
import numpy as np
import pytest

from services.abm.actions import encode_action
from services.abm.planner import PlanningLearner


def _step(s, u):
    # 4 legs x (pos_v, pos_h): options 1/2 set pos_v +1/-1, 3/4 set pos_h +1/-1
    out = list(s)
    for leg in range(4):
        a = (u // 5 ** leg) % 5
        if a in (1, 2):
            out[2 * leg] = 1 if a == 1 else -1
        elif a in (3, 4):
            out[2 * leg + 1] = 1 if a == 3 else -1
    return tuple(out)


def _run(L, n, s=(1, 1) * 4):
    for _ in range(n):
        u = L.act(0, s)
        w = _step(s, u)
        ach = w[1] == -1 and s[1] == 1           # leg0 pushing back: the goal
        L.update_shared(s, u, w, -1.0, 0.0, {0: ach})
        s = w
    return s


def test_posture_model_predicts_untried_and_plans():
    L = PlanningLearner(seed=0, plan_sweeps=3)
    s = (1, 1) * 4
    for a in range(5):                            # every option seen on every leg from s
        u = encode_action((a,) * 4)
        L.update_shared(s, u, _step(s, u), -1.0, 0.0, {0: a == 4})
    u = encode_action((4, 0, 2, 3))               # untried: predicted from the per-leg model
    assert L.tried(0, s)[u] == 0
    assert L._leg_predict(s, u) == _step(s, u)
    _run(L, 300)
    assert L.greedy(0, s) % 5 == 4                # leg0 h_rt achieves the goal


def test_planner_round_trip():
    a = PlanningLearner(seed=3, plan_sweeps=1, optimism=0.5)
    s = _run(a, 100)
    b = PlanningLearner(seed=3, plan_sweeps=1, optimism=0.5)
    b.load_state_dict(msgpack.unpackb(msgpack.packb(a.state_dict())))
    assert _run(a, 40, s) == _run(b, 40, s)
    np.testing.assert_allclose(a.evaluations(0, s), b.evaluations(0, s))


def test_planner_plans_every_nth_update_and_resumes_the_count():
    a = PlanningLearner(seed=3, plan_sweeps=1, plan_every=3)
    s = _run(a, 10)
    assert a._since_plan == 1  # planned after updates 3, 6 and 9
    b = PlanningLearner(seed=3, plan_sweeps=1, plan_every=3)
    b.load_state_dict(msgpack.unpackb(msgpack.packb(a.state_dict())))
    assert b._since_plan == 1
    assert _run(a, 20, s) == _run(b, 20, s)
    np.testing.assert_allclose(a.evaluations(0, s), b.evaluations(0, s))
    with pytest.raises(ValueError, match="plan_every"):
        PlanningLearner(plan_every=0)

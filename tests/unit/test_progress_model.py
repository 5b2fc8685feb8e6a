"""The progress model behind stall_guide: additive over the legs, per state and mode."""
import numpy as np
import pytest

from services.abm.actions import encode_action
from services.levels.progress_model import ProgressModel


def test_predicts_untried_actions_from_per_leg_effects():
    rng = np.random.default_rng(0)
    effect = 0.5 * rng.normal(size=(4, 4, 5))  # (mode, leg, option): the "physics" of one posture
    s = (1, -1) * 4
    m = ProgressModel(lr_min=0.05)
    tried = [tuple(int(x) for x in rng.integers(5, size=4)) for _ in range(40)]
    for _ in range(100):
        for legs in tried:
            m.update(s, encode_action(legs), [effect[c, range(4), list(legs)].sum() for c in range(4)])
    untried = [legs for legs in np.ndindex(5, 5, 5, 5) if legs not in tried][:200]
    u = np.array([encode_action(legs) for legs in untried])
    for c in range(4):
        want = np.array([effect[c, range(4), list(legs)].sum() for legs in untried])
        got = m.predict(s, c, u)
        # additive effects are identifiable up to a constant shared by the legs; the sum is not
        assert np.corrcoef(got, want)[0, 1] > 0.95 and np.abs(got - want).mean() < 0.15


def test_unseen_state_predicts_nothing_and_state_round_trips():
    m = ProgressModel()
    assert not m.predict((1,) * 8, 0, np.arange(5)).any()
    m.update((1,) * 8, 7, [1.0, -1.0, 0.5, -0.5])
    m2 = ProgressModel()
    m2.load_state_dict(m.state_dict())
    assert np.allclose(m2.predict((1,) * 8, 2, np.arange(625)), m.predict((1,) * 8, 2, np.arange(625)))
    with pytest.raises(ValueError):
        ProgressModel(lr_min=0)

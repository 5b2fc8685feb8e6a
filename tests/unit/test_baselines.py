"""The baseline bench's pure parts, without torch: the flat action wrapper, the
cost per performed step and its window, the step monitor, the missing extra."""
import builtins

import gymnasium as gym
import numpy as np
import pytest

from deploy.baselines.measure import StepCosts
from deploy.baselines.wrappers import FlatActions, StepCostMonitor
from services.abm.actions import decode_action, encode_action


class Scripted(gym.Env):
    """MultiDiscrete([5]*4) actions; info cost/performed from a script, one entry a tick."""

    def __init__(self, script):
        self.script, self.i = list(script), 0
        self.action_space = gym.spaces.MultiDiscrete([5, 5, 5, 5])
        self.observation_space = gym.spaces.MultiDiscrete([3] * 8)
        self.actions = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(8, dtype=np.int64), {}

    def step(self, action):
        self.actions.append(np.asarray(action).copy())
        cost, performed = self.script[self.i % len(self.script)]
        self.i += 1
        return np.zeros(8, dtype=np.int64), -cost, False, False, {"cost": cost, "performed": performed}


def test_flat_actions_is_the_abms_action_code():
    env = FlatActions(Scripted([(1.0, False)]))
    assert env.action_space == gym.spaces.Discrete(625)
    env.reset(seed=0)
    for u in (0, 1, 5, 124, 311, 624):
        env.step(u)
        assert tuple(env.unwrapped.actions[-1]) == decode_action(u)
        assert env.reverse_action(env.unwrapped.actions[-1]) == u == encode_action(decode_action(u))
    assert tuple(env.unwrapped.actions[1]) == (1, 0, 0, 0)   # leg0 is the least significant digit
    assert env.unwrapped.actions[0].dtype == env.unwrapped.action_space.dtype
    with pytest.raises(ValueError, match="MultiDiscrete"):
        FlatActions(gym.make("CartPole-v1"))


def test_a_step_costs_the_ticks_since_the_last_performed_one():
    c = StepCosts(window=2)
    got = [c.feed(t, cost, p) for t, (cost, p) in enumerate([(1, False), (2, True), (3, True), (1, False)], 1)]
    assert got == [None, 3.0, 3.0, None]
    c.reset()                     # a reset drops the unfinished tick
    assert c.feed(5, 2.0, True) == 2.0
    assert c.ticks == [2, 3, 5] and c.costs == [3.0, 3.0, 2.0]


def test_window_within_best_and_final():
    c = StepCosts(window=3)
    assert c.recent() is None and c.best() == (None, None) and c.final() is None
    assert c.ticks_to_within(5.0) is None
    for t, cost in enumerate([12, 12, 9, 6, 6, 6, 8, 8, 8], 1):
        c.feed(10 * t, cost, True)
    assert c.rolling() == [11, 9, 7, 6, 20 / 3, 22 / 3, 8]
    assert c.ticks_to_within(6.5) == 50      # 7 <= 1.1 * 6.5 first at the 5th step (tick 50)
    assert c.ticks_to_within(7.0, tol=0.0) == 50
    assert c.ticks_to_within(5.0) is None    # never within 10% of 5
    assert c.ticks_to_within(None) is None   # the ABM did not converge: nothing to reach
    assert c.best() == (6, 60)
    assert c.recent() == 8
    assert c.final() == sum([12, 12, 9, 6, 6, 6, 8, 8, 8][-20:]) / 9   # fewer than 20 steps: all


def test_the_baselines_own_convergence_is_the_abms_criterion():
    from services.abm.costs import converged_at

    c = StepCosts()
    costs = [30.0 - t for t in range(20)] + [8.0] * 60
    for t, x in enumerate(costs, 1):
        c.feed(t, x, True)
    assert c.converged_at() == converged_at(list(range(1, 81)), costs) is not None


def test_monitor_counts_up_to_the_budget_and_reports():
    seen = []
    env = StepCostMonitor(Scripted([(1.0, False), (2.0, True)]), budget=5,
                          report=lambda m: seen.append(m.ticks), report_every=2)
    env.reset(seed=1)
    for _ in range(8):
        env.step(np.zeros(4, dtype=np.int64))
    assert env.ticks == 5 and env.stepped == 8 and env.episodes == 1
    assert env.costs.ticks == [2, 4] and env.costs.costs == [3.0, 3.0]
    assert env.cost == 1 + 2 + 1 + 2 + 1     # the counted ticks' costs
    assert seen == [2, 4, 5]                 # every 2 ticks, and at the budget


@pytest.fixture
def no_extra(monkeypatch):
    """As if stable-baselines3 and torch were not installed."""
    real = builtins.__import__

    def imp(name, *a, **kw):
        if name.split(".")[0] in ("stable_baselines3", "torch"):
            raise ImportError(f"No module named '{name}'", name=name)
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", imp)


def test_missing_extra_says_how_to_install(no_extra):
    from deploy.bench.baselines import MissingExtra, require_extra

    with pytest.raises(MissingExtra, match=r"pip install -e '\.\[baselines\]'"):
        require_extra()


def test_missing_extra_stops_the_cli_with_a_message(no_extra, capsys):
    from deploy.cli import main

    assert main(["bench", "baselines", "--json", "--ticks", "10"]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[baselines]'" in err and "Traceback" not in err


def test_a_budget_of_no_ticks_is_refused(capsys):
    from deploy.cli import main

    assert main(["bench", "baselines", "--ticks", "0"]) == 2
    assert "--ticks 0: expected a positive number of ticks" in capsys.readouterr().err

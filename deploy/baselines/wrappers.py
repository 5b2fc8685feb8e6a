"""Gymnasium wrappers of the baseline bench.

:class:`FlatActions`: DQN needs a ``Discrete`` action space, the environment
has ``MultiDiscrete([5, 5, 5, 5])`` (one of hold, v_ex, v_rt, h_ex, h_rt per
leg, Eq. 11). The flat index is the ABM's own joint action code (Eq. 12,
``services.abm.actions``: ``u = sum_i a_i * 5**i``, leg0 least significant),
so ``Discrete(625)`` action u is the ABM's action u.

:class:`StepCostMonitor`: counts the learner's ticks and its performed steps'
costs (:class:`deploy.baselines.measure.StepCosts`) from ``info["cost"]`` and
``info["performed"]``, up to a budget of ticks; ticks past it (an algorithm
that steps in whole rollouts may overshoot) are stepped but not counted.
"""
from __future__ import annotations

from typing import Callable

import gymnasium as gym
import numpy as np

from services.abm.actions import decode_action, encode_action

from deploy.baselines.measure import StepCosts


class FlatActions(gym.ActionWrapper):
    """``MultiDiscrete([n] * legs)`` as ``Discrete(n ** legs)``, the ABM's action code."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, gym.spaces.MultiDiscrete) or len(set(space.nvec.tolist())) != 1:
            raise ValueError(f"FlatActions: expected a MultiDiscrete action space of equal sizes, got {space}")
        self.n_legs, self.n_options = len(space.nvec), int(space.nvec[0])
        self.action_space = gym.spaces.Discrete(self.n_options ** self.n_legs)

    def action(self, action) -> np.ndarray:
        legs = decode_action(int(action), self.n_legs, self.n_options)
        return np.array(legs, dtype=self.env.action_space.dtype)

    def reverse_action(self, action) -> int:
        return encode_action([int(a) for a in action], self.n_options)


class StepCostMonitor(gym.Wrapper):
    """Counts ticks and performed steps' costs of whatever steps the environment,
    up to ``budget`` ticks; ``report(monitor)`` is called every ``report_every`` ticks."""

    def __init__(self, env: gym.Env, budget: int, report: Callable[["StepCostMonitor"], None] | None = None,
                 report_every: int = 1000):
        super().__init__(env)
        self.budget, self.report, self.report_every = int(budget), report, int(report_every)
        self.costs = StepCosts()
        self.ticks = 0        # ticks counted (at most budget)
        self.cost = 0.0       # the sum of their costs
        self.stepped = 0      # ticks stepped in all
        self.episodes = 0

    def reset(self, **kw):
        self.costs.reset()
        self.episodes += 1
        return self.env.reset(**kw)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.stepped += 1
        if self.ticks < self.budget:
            self.ticks += 1
            self.cost += float(info["cost"])
            self.costs.feed(self.ticks, info["cost"], info["performed"])
            if self.report and (self.ticks % self.report_every == 0 or self.ticks == self.budget):
                self.report(self)
        return obs, reward, terminated, truncated, info

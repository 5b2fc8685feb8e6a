"""A toy task with cyclic goals, for tests and quick comparisons of learners.

:class:`RingTask`: ``n_states`` states on a ring and ``n_actions`` actions. In
each state one (hidden, seeded) action steps forward (+1), another steps
backward (-1), every other action leaves the state unchanged. Commands:
``0`` = go forward, ``1`` = go backward. Reinforcements mimic the locomotion
ABM: ``r_e = -1`` every tick (Eq. 16, easy), ``r_s = 0``, ``r_g = 0`` if the
command was performed else ``-1`` (Eq. 15).

``goal="step"``: a command is performed by every step in its direction (the
goal is the transition, Eq. 6); optimal cost per lap = ``n_states``.
``goal="lap"``: the ring is one-way (the backward action has no effect:
otherwise stepping back and forth across the goal transition would beat the
lap) and only one step per lap performs a command: ``n-1 -> 0`` for command 0,
``n//2 - 1 -> n//2`` for command 1. Value must be propagated back over the
whole cycle (like the stance phase of a gait that alone moves the body);
optimal cost per lap = ``2*n_states - 1`` for both commands.

``slip``: probability that an action has no effect (a stochastic world).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .protocol import Outcome
from .reinforcement import ReinforcementWeights, goal_reinforcement

UNIT = ReinforcementWeights()  # Eq. 1 with a_e = a_g = a_s = 1

FORWARD, BACKWARD = 0, 1


class RingTask:
    def __init__(self, n_states: int = 6, n_actions: int = 8, goal: str = "step",
                 slip: float = 0.0, seed: int = 0):
        if n_actions < 2 or n_states < 3:
            raise ValueError("need n_actions >= 2 and n_states >= 3")
        if goal not in ("step", "lap"):
            raise ValueError("goal must be 'step' or 'lap'")
        self.n_states, self.n_actions, self.goal, self.slip = n_states, n_actions, goal, slip
        rng = np.random.default_rng(seed)
        self.rng = np.random.default_rng(seed + 1)
        self.fwd = np.empty(n_states, dtype=int)
        self.bwd = np.empty(n_states, dtype=int)
        for s in range(n_states):
            a, b = rng.choice(n_actions, size=2, replace=False)
            self.fwd[s], self.bwd[s] = a, b

    def step(self, s: int, u: int) -> int:
        if self.slip and self.rng.random() < self.slip:
            return s
        if u == self.fwd[s]:
            return (s + 1) % self.n_states
        if u == self.bwd[s] and self.goal == "step":
            return (s - 1) % self.n_states
        return s

    def achieved(self, s: int, w: int) -> dict[int, bool]:
        """Judgement of one transition for both commands (a pure function of it)."""
        n = self.n_states
        if self.goal == "step":
            return {FORWARD: w == (s + 1) % n, BACKWARD: w == (s - 1) % n}
        return {0: s == n - 1 and w == 0, 1: s == n // 2 - 1 and w == n // 2}

    def optimal_lap_cost(self) -> float:
        return float(self.n_states if self.goal == "step" else 2 * self.n_states - 1)

    def greedy_forms_cycle(self, learner, command: int) -> bool:
        target = self.bwd if (command == BACKWARD and self.goal == "step") else self.fwd
        return all(learner.greedy(command, (s,)) == target[s] for s in range(self.n_states))


@dataclass
class RingRun:
    lap_costs: dict[int, list[float]] = field(default_factory=lambda: {FORWARD: [], BACKWARD: []})
    lap_ticks: dict[int, list[int]] = field(default_factory=lambda: {FORWARD: [], BACKWARD: []})
    cycle_since: dict[int, int | None] = field(default_factory=lambda: {FORWARD: None, BACKWARD: None})
    cycle_ticks: dict[int, int] = field(default_factory=lambda: {FORWARD: 0, BACKWARD: 0})
    ticks: int = 0


def run_ring(task: RingTask, learner, ticks: int, commands=(FORWARD,), switch_every: int = 0,
             shared: bool = False, start: int = 0) -> RingRun:
    """Drive ``learner`` on ``task`` for ``ticks`` ticks.

    The command cycles through ``commands``, switching every ``switch_every`` laps
    (0: never). ``shared``: judge every transition for all ``commands`` at once
    (one :class:`~services.abm.protocol.Outcome` each in the learner's ``update``),
    else only for the current one. ``r_t = r_e + r_g + r_s`` (Eq. 1, unit weights).
    Records per-command lap costs (sum of -r_t
    from one completed lap to the next), the first tick from which the greedy
    policy formed the command's cycle without breaking again, and the number of
    ticks at which it formed the cycle."""
    out = RingRun()
    s, k, laps_in_cmd = start, 0, 0
    cost, progress = 0.0, 0
    for t in range(ticks):
        c = commands[k]
        u = learner.act(c, (s,))
        w = task.step(s, u)
        ach = task.achieved(s, w)
        r_e, r_s = -1.0, 0.0
        judged = commands if shared else (c,)
        learner.update((s,), u, (w,), [Outcome(cc, UNIT.total(r_e, goal_reinforcement(ach[cc]), r_s), ach[cc])
                                       for cc in judged])
        cost += -(r_e + r_s + (0.0 if ach[c] else -1.0))
        sign = -1 if (c == BACKWARD and task.goal == "step") else 1
        progress += sign * (((w - s + 1) % task.n_states) - 1)
        if progress >= task.n_states:    # one lap in the commanded direction
            out.lap_costs[c].append(cost)
            out.lap_ticks[c].append(t + 1)
            cost, progress = 0.0, 0
            laps_in_cmd += 1
            if switch_every and laps_in_cmd >= switch_every:
                k, laps_in_cmd = (k + 1) % len(commands), 0
        for cc in commands:
            ok = task.greedy_forms_cycle(learner, cc)
            out.cycle_ticks[cc] += ok
            if not ok:
                out.cycle_since[cc] = None
            elif out.cycle_since[cc] is None:
                out.cycle_since[cc] = t + 1
        s = w
    out.ticks = ticks
    return out

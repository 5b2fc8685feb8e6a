"""A cyclic goal the learner must solve: a ring where the goal is a transition
(Eq. 6). The paper's rule must make the greedy policy form the cycle and
bring the cost per lap down to the optimum."""
import numpy as np
import pytest

from services.abm.learner import TDLearner, TDParams
from services.abm.toy import BACKWARD, FORWARD, RingTask, run_ring


def learn(goal, commands, shared, seed, ticks=6000, q_init=0.0):
    # q_init 0, no dearer than a step: the 'step' ring has forward/back loops that a
    # pessimistic start (-8) does not escape, its untried actions looking worse than any
    # tried one (services.abm.exploration)
    task = RingTask(6, 8, goal=goal, seed=seed)
    L = TDLearner(TDParams(q_init=q_init), n_actions=8, seed=seed)
    run = run_ring(task, L, ticks, commands=commands, switch_every=2 if len(commands) > 1 else 0,
                   shared=shared)
    return task, L, run


@pytest.mark.parametrize("goal", ["step", "lap"])
@pytest.mark.parametrize("commands,shared", [((FORWARD,), False), ((FORWARD, BACKWARD), True)])
def test_learns_the_cycle(goal, commands, shared):
    for seed in (0, 1):
        task, L, run = learn(goal, commands, shared, seed)
        for c in commands:
            assert run.cycle_since[c] is not None, f"seed {seed} command {c}: no cycle"
            assert task.greedy_forms_cycle(L, c)
            costs = run.lap_costs[c]
            opt = task.optimal_lap_cost()
            assert len(costs) >= 25
            assert np.mean(costs[:3]) > np.mean(costs[-20:])            # improved
            # converged (the bonus has decayed below the gap to the next best action)
            assert np.median(costs[-20:]) == opt
            assert greedy_lap_cost(task, L, c) == opt                   # the policy itself


def greedy_lap_cost(task, L, c):
    """Cost of one lap following the greedy policy (no exploration, no learning)."""
    s, cost = 0, 0.0
    for _ in range(task.n_states * 3):
        w = task.step(s, L.greedy(c, (s,)))
        cost += 1.0 + (0.0 if task.achieved(s, w)[c] else 1.0)
        s = w
        if s == 0:
            return cost
    return float("inf")


def test_goal_transition_values_follow_eq6():
    """Converged forward values on the 'step' ring: every forward step achieves the
    goal, so Q[s, fwd] -> r_t = -1 (Q_virtual = 0)."""
    task, L, run = learn("step", (FORWARD,), False, seed=0, ticks=3000)
    for s in range(6):
        assert L.evaluations(FORWARD, (s,))[task.fwd[s]] == pytest.approx(-1.0, abs=1e-2)


def test_shared_judgement_speeds_up_learning_two_commands():
    def ticks(shared):
        out = []
        for seed in range(4):
            _, _, run = learn("lap", (FORWARD, BACKWARD), shared, seed, 1500)
            out.append(max(run.cycle_since.values()))
        return np.median(out)
    assert ticks(True) < ticks(False)


def test_the_pessimistic_default_solves_the_sparse_goal_ring():
    for seed in (0, 1):
        task, L, run = learn("lap", (FORWARD, BACKWARD), True, seed, 3000, q_init=-8.0)
        for c in (FORWARD, BACKWARD):
            assert run.cycle_since[c] is not None
            assert greedy_lap_cost(task, L, c) == task.optimal_lap_cost()
            assert np.median(run.lap_costs[c][-20:]) == task.optimal_lap_cost()

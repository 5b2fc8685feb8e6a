"""The PettingZoo ParallelEnv of several robots in one world (deploy/envs/parallel.py):
PettingZoo's API test, each robot's trajectory as if alone, and agents that finish."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from deploy.envs import LocomotionEnv, LocomotionParallelEnv


def test_passes_pettingzoos_parallel_api_test():
    env = LocomotionParallelEnv(render_mode="rgb_array")
    try:
        parallel_api_test(env, num_cycles=20)
        assert env.possible_agents == ["r0", "r1"]   # deploy/collective.toml's robots
        env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.shape[1] == 2 * frame.shape[0] * 4 // 3
    finally:
        env.close()


def test_each_robot_moves_as_if_alone_and_is_rewarded_alike():
    # r0 stands where the single robot stands: the world steps it bit for bit alike
    # (world/sim.py), whatever r1 does beside it
    par, single = LocomotionParallelEnv(obs="raw", max_cycles=30), LocomotionEnv(obs="raw")
    try:
        obs, _ = par.reset(seed=1)
        o, _ = single.reset(seed=1)
        assert np.array_equal(obs["r0"], o) and np.array_equal(obs["r1"], o)
        rng = np.random.default_rng(2)
        for k in range(30):
            a, b = rng.integers(0, 5, 4), rng.integers(0, 5, 4)
            obs, rew, term, trunc, infos = par.step({"r0": a, "r1": b})
            o, r, _, _, info = single.step(a)
            assert np.array_equal(obs["r0"], o) and rew["r0"] == r and infos["r0"] == info, k
            assert trunc == {"r0": k == 29, "r1": k == 29}
        assert par.agents == []
        with pytest.raises(RuntimeError, match="reset"):
            par.step({})
    finally:
        par.close()
        single.close()


class _FallingWorld:
    """r1 falls at the second tick (a flat world has nowhere to fall from)."""

    def __init__(self, world):
        self.world, self.ticks, self.acts = world, 0, []

    def reset(self, seed):
        self.ticks = 0
        return self.world.reset(seed)

    def step(self, actions):
        self.acts.append(dict(actions))
        self.ticks += 1
        out = self.world.step(actions)
        if self.ticks >= 2:
            out["r1"] = dataclasses.replace(out["r1"], fallen=True)
        return out

    def close(self):
        self.world.close()


def test_a_fallen_agent_leaves_and_its_robot_holds():
    env = LocomotionParallelEnv(max_cycles=5)
    env.world = _FallingWorld(env.world)
    try:
        env.reset(seed=0)
        env.step({"r0": [1, 1, 1, 1], "r1": [1, 1, 1, 1]})
        *_, term, trunc, _ = env.step({"r0": [1, 1, 1, 1], "r1": [1, 1, 1, 1]})
        assert term == {"r0": False, "r1": True} and env.agents == ["r0"]
        with pytest.raises(ValueError, match="not live: \\['r1'\\]"):
            env.step({"r0": [0, 0, 0, 0], "r1": [0, 0, 0, 0]})
        obs, *_ = env.step({"r0": [0, 0, 0, 0]})
        assert set(obs) == {"r0"} and env.world.acts[-1] == {"r0": [0, 0, 0, 0]}   # r1 is not driven
        with pytest.raises(ValueError, match="missing: \\['r0'\\]"):
            env.step({})
    finally:
        env.close()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="max_cycles"):
        LocomotionParallelEnv(max_cycles=0)
    with pytest.raises(ValueError, match="external controller"):
        LocomotionParallelEnv(deployment="deploy/envs/external.toml")
    env = LocomotionParallelEnv()
    try:
        with pytest.raises(ValueError, match="agent: expected one of"):
            env.observation_space("r7")
    finally:
        env.close()

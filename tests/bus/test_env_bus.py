"""dacs/Locomotion-v0 over the bus: the environment as the external controller of a
real `dacs up` (deploy/envs/external.toml), against the same environment in one process."""
from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dacs_bus import keys
from deploy.security import open_client
from deploy.envs import LocomotionEnv
from deploy.envs.bus import WorldGone

from .conftest import HERE, wait_for

pytestmark = pytest.mark.bus
EXTERNAL = HERE.parents[1] / "deploy" / "envs" / "external.toml"
TICKS = 200


@pytest.mark.filterwarnings("ignore:.*A Box observation space m")  # raw forces have no bound
@pytest.mark.filterwarnings("ignore:.*alternative render modes")  # made without gymnasium.make
def test_the_environment_drives_a_running_world(up_factory):
    up = up_factory(EXTERNAL, "--ticks", TICKS, "--drive")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    env, local = LocomotionEnv(bus=up.endpoint, obs="raw"), LocomotionEnv(obs="raw")
    try:
        # the world has not stepped: the episode starts at the start pose, as in one process
        o, info = env.reset(seed=1)
        lo, _ = local.reset(seed=1)
        assert np.array_equal(o, lo) and info["command"] == "forward"
        assert up.by_name()["r0.locomotion"]["key"] == keys.alive("r0", "locomotion")  # our token
        rng = np.random.default_rng(1)
        steps = 0
        seen = []
        with open_client(up.endpoint) as s:
            s.declare_subscriber(keys.act("r0"), lambda smp: seen.append(str(smp.encoding)))
            for _ in range(30):   # the world waits for our act each tick: the same physics, tick by tick
                a = rng.integers(0, 5, 4)
                o, r, term, trunc, info = env.step(a)
                lo, lr, _, _, linfo = local.step(a)
                steps += 1
                assert np.array_equal(o, lo) and r == lr and info == linfo, steps
            wait_for(lambda: len(seen) >= 20, 10, what="our acts seen on the bus")
        assert set(seen) == {"application/msgpack;dacs/act/v1"}   # the payload says what it is

        # a malformed message on the robot's sense key is rejected and counted; the env goes on
        with open_client(up.endpoint, role="drive") as s:
            s.put(keys.sense("r0"), b"\x93not a sense")
            wait_for(lambda: env.world.rejected == 1, 10, what="the reject counted")
        env.step([0, 0, 0, 0])
        steps += 1

        # reset over the bus: the world puts the robot back and steps it holding
        o, _ = env.reset()
        lo, _ = local.reset()
        lo, *_ = local.step([0, 0, 0, 0])
        assert np.allclose(o, lo, atol=1e-4)  # a restored state: ~1e-6 m from a fresh world (local.py)
        steps += 1
        check_env(env)  # Gymnasium's checker, over the bus

        # another controller takes over the robot, with the run's credential file for it
        env.close()
        env = LocomotionEnv(bus=up.endpoint, credentials=up.out / "security" / "services" / "r0.locomotion.json")
        o, _ = env.reset(seed=2)
        assert env.world.tick > steps
        # the world's run ends: the environment says so instead of waiting forever
        with pytest.raises(WorldGone, match="finished its run"):
            for _ in range(TICKS):
                env.step([1, 2, 1, 2])
    finally:
        env.close()
        local.close()
    assert up.proc.wait(timeout=60) == 0, up.output()[-3000:]   # the job (the world) ended its run

"""Gymnasium and PettingZoo environments of the locomotion task (docs/tools.md).

Importing this package registers ``dacs/Locomotion-v0`` with Gymnasium::

    import gymnasium
    import deploy.envs                      # or: gymnasium.make("deploy.envs:dacs/Locomotion-v0")
    env = gymnasium.make("dacs/Locomotion-v0", command="forward")   # obs="raw", bus="tcp/...", phase=...

Gymnasium 1.x loads no plugins from entry points (its plugin system was removed in
1.0.0), so the registration runs on import. :class:`LocomotionParallelEnv` is the
PettingZoo ``ParallelEnv`` of several robots in one world.
"""
from __future__ import annotations

from gymnasium.envs.registration import register, registry

from deploy.envs.locomotion import LocomotionEnv
from deploy.envs.parallel import LocomotionParallelEnv

ENV_ID = "dacs/Locomotion-v0"
EPISODE_TICKS = 200  # one period of the gait drive's schedule in deploy/paper.toml


def register_envs() -> None:
    """Register ``dacs/Locomotion-v0`` (once)."""
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="deploy.envs.locomotion:LocomotionEnv", max_episode_steps=EPISODE_TICKS)


register_envs()

__all__ = ["ENV_ID", "EPISODE_TICKS", "LocomotionEnv", "LocomotionParallelEnv", "register_envs"]

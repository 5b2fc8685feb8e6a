"""``dacs/Locomotion-v0``: the locomotion task of ``deploy/paper.toml`` as a Gymnasium environment.

One step is one tick of the world (0.2 s): the action sets the four legs'
actuators (``MultiDiscrete([5, 5, 5, 5])``, per leg 0 hold, 1 v_ex, 2 v_rt, 3 h_ex,
4 h_rt: Eq. 11, as the locomotion level's ``act``), and the reward is the r_t the
locomotion ABM is given for that tick under the gait drive's judgement
(:mod:`deploy.envs.task`). ``info`` at every step:

* ``cost`` = -reward; ``r_g``, ``r_e``, ``r_s``: Eq. 1's terms;
* ``performed``: the drive judged that the tick completed a step of the command;
* ``step_cost``: on a performed tick, that step's cost (``services.abm.costs``:
  the sum of ``cost`` since the episode's last performed step, or its start),
  else None: the figure of ``steps.csv`` and of the convergence criterion;
* ``motion``: the body's motion over the tick (forward m, lateral m, yaw rad).

``terminated``: the robot fell or flipped over (:func:`~deploy.envs.task.terminal`);
``truncated``: the registration's ``TimeLimit`` (200 ticks: one period of the
drive's schedule in ``deploy/paper.toml``). ``reset(seed=s)`` seeds the
environment and builds a fresh world: the same seed and actions give the same
trajectory. ``reset(options={"command": "left"})`` sets the command for that
episode (other option keys are ignored).

In one process (default) it runs the deployment's world file with its robot's
task; ``phase`` names one of its phases whose faults then hold (e.g.
``"crippled"``). With ``bus=ENDPOINT`` it is the external controller of robot
``robot`` of a running ``dacs up`` (:mod:`deploy.envs.bus`), joining with that
controller's credential (or ``credentials``, a file).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from services.levels.progress import MODES

from deploy.envs import task as T
from deploy.envs.local import LocalWorld


def check_action(action) -> list[int]:
    """Four leg commands 0..4, or a ValueError that says what was expected."""
    a = np.asarray(action)
    if a.shape != (4,) or not (np.issubdtype(a.dtype, np.integer)) or a.min() < 0 or a.max() > 4:
        raise ValueError(f"action: expected 4 integers 0..4 (per leg: hold, v_ex, v_rt, h_ex, h_rt), "
                         f"got {action!r}")
    return [int(x) for x in a]


class LocomotionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, command: str | int = "forward", obs: str = "quantized", deployment: str | None = None,
                 robot: str | None = None, phase: str | None = None, bus: str | None = None,
                 controller: str = "locomotion", credentials: str | None = None, render_mode: str | None = None):
        if render_mode is not None and (render_mode not in self.metadata["render_modes"] or bus is not None):
            raise ValueError(f"render_mode: expected None or 'rgb_array' (in one process), got {render_mode!r}")
        self.command = T.command_index(command)
        self.obs_kind = obs
        self.observation_space = T.observation_space(obs)
        self.action_space = T.action_space()
        self.render_mode = render_mode
        if bus is not None:
            if phase is not None:
                raise ValueError("phase: over the bus the running deployment's phases hold; expected phase=None")
            dep, self.task = T.load_task(deployment)
            from deploy.envs.bus import BusWorld
            self.robot = robot or "r0"
            self.world = BusWorld(bus, self.robot, controller, credentials=credentials)
        else:
            dep, self.task = T.load_task(deployment, robot)
            self.robot = T.task_robot(dep, robot).name
            faults = []
            if phase is not None:
                names = [p.name for p in dep.phases]
                if phase not in names:
                    raise ValueError(f"phase: expected one of {names} (of {dep.path}), got {phase!r}")
                faults = [f for f in dep.phases[names.index(phase)].faults if f["robot"] == self.robot]
            self.world = LocalWorld(dep.world_file, (self.robot,), faults)
        self.episode: T.Episode | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        command = self.command
        if options and "command" in options:
            command = T.command_index(options["command"])
        sense = self.world.reset(int(self.np_random.integers(2**31)))[self.robot]
        self.episode = self.task.episode(command)
        self.episode.start(sense)
        return T.observe(sense, command, self.obs_kind), {"command": MODES[command], "tick": 0}

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("step before reset: call reset() first")
        sense = self.world.step({self.robot: check_action(action)})[self.robot]
        reward, info = self.episode.judge(sense)
        return T.observe(sense, self.episode.command, self.obs_kind), reward, T.terminal(sense), False, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.world.render(self.robot)
        return None

    def close(self):
        world = getattr(self, "world", None)
        if world is not None:
            world.close()
        super().close()

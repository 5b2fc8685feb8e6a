"""The locomotion task of several robots in one world, as a PettingZoo ``ParallelEnv``.

The agents are a deployment's robots with levels (default ``deploy/collective.toml``:
``r0`` and ``r1``, 8 m apart on one clock), each with its own task (its bottom
level's costs, its gait drive's judge: :mod:`deploy.envs.task`), and each with
the spaces, rewards and ``info`` of ``dacs/Locomotion-v0``
(:mod:`deploy.envs.locomotion`). All robots step together, one tick per
``step``. An agent that fell or flipped over is terminated and leaves
``agents``; its robot holds from then on while the others go on. After
``max_cycles`` steps every agent is truncated. ``reset(seed=s)`` builds a fresh
world; ``options={"command": ...}`` sets every agent's command for the episode
(other keys are ignored: PettingZoo's API test passes its own).
"""
from __future__ import annotations

import functools

import numpy as np
from pettingzoo import ParallelEnv

from services.levels.progress import MODES

from deploy.envs import task as T
from deploy.envs.local import LocalWorld
from deploy.envs.locomotion import check_action

COLLECTIVE = T.PAPER.parent / "collective.toml"


class LocomotionParallelEnv(ParallelEnv):
    metadata = {"name": "dacs_locomotion_v0", "render_modes": ["rgb_array"], "render_fps": 5,
                "is_parallelizable": True}

    def __init__(self, command: str | int = "forward", obs: str = "quantized", deployment: str | None = None,
                 phase: str | None = None, max_cycles: int = 200, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
            raise ValueError(f"max_cycles: expected an integer >= 1, got {max_cycles!r}")
        self.command = T.command_index(command)
        self.obs_kind = obs
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        dep = T.deployment_file(deployment if deployment is not None else COLLECTIVE)
        external = [r.name for r in dep.robots if not r.levels]
        if external:
            raise ValueError(f"{dep.path}: robots {external} have an external controller; expected every "
                             f"robot with levels (their tasks)")
        self.tasks = {r.name: T.Task.from_robot(T.task_robot(dep, r.name)) for r in dep.robots}
        self.possible_agents = list(self.tasks)
        self.agents: list[str] = []
        faults = []
        if phase is not None:
            names = [p.name for p in dep.phases]
            if phase not in names:
                raise ValueError(f"phase: expected one of {names} (of {dep.path}), got {phase!r}")
            faults = dep.phases[names.index(phase)].faults
        self.world = LocalWorld(dep.world_file, self.possible_agents, faults)
        self._obs_space = T.observation_space(obs)
        self._act_space = T.action_space()
        self.episodes: dict[str, T.Episode] = {}
        self.cycles = 0
        self.np_random = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        self._known(agent)
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        self._known(agent)
        return self._act_space

    def _known(self, agent) -> None:
        if agent not in self.possible_agents:
            raise ValueError(f"agent: expected one of {self.possible_agents}, got {agent!r}")

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        command = self.command
        if options and "command" in options:
            command = T.command_index(options["command"])
        senses = self.world.reset(int(self.np_random.integers(2**31)))
        self.agents = list(self.possible_agents)
        self.cycles = 0
        self.episodes = {a: self.tasks[a].episode(command) for a in self.agents}
        for a in self.agents:
            self.episodes[a].start(senses[a])
        obs = {a: T.observe(senses[a], command, self.obs_kind) for a in self.agents}
        return obs, {a: {"command": MODES[command], "tick": 0} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step with no live agents: call reset() first")
        unknown = set(actions) - set(self.agents)
        missing = set(self.agents) - set(actions)
        if unknown or missing:
            raise ValueError(f"actions: expected one for each live agent {self.agents}"
                             + (f"; not live: {sorted(unknown)}" if unknown else "")
                             + (f"; missing: {sorted(missing)}" if missing else ""))
        acts = {a: check_action(actions[a]) for a in self.agents}
        senses = self.world.step(acts)   # finished agents' robots hold
        self.cycles += 1
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            ep = self.episodes[a]
            rewards[a], infos[a] = ep.judge(senses[a])
            obs[a] = T.observe(senses[a], ep.command, self.obs_kind)
            terms[a] = T.terminal(senses[a])
            truncs[a] = self.cycles >= self.max_cycles
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return np.concatenate([self.world.render(a) for a in self.possible_agents], axis=1)

    def close(self):
        self.world.close()

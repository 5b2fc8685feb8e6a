"""The locomotion task as the environments see it: observations, r_t, termination (pure, no I/O).

A task is read from a deployment file's robot (``deploy/paper.toml``'s ``r0`` by
default): its bottom level's parameters give the body's own reinforcements
(:class:`~services.levels.locomotion.BodyCosts`: r_e of Eq. 16, r_s of Eq. 17, and
Eq. 1's weights a_e, a_g, a_s) and the level above it is the gait drive whose
judge gives r_g (Eq. 15, :class:`~services.levels.gait_drive.GaitDriveLevel` with
the one commanded mode as its schedule). Nothing of them is re-implemented here:
the reward of a step is the r_t that the locomotion level's trace writes for the
same tick, ``a_e r_e + a_g r_g + a_s r_s``, unshaped.

Observations (``obs``):

* ``"quantized"``: what the locomotion ABM classifies (Eqs. 13, 14, 17), as a
  ``MultiDiscrete``: per leg (leg0 first) force_q (f_v, f_h) + 1 (0, 1, 2), then
  per leg pos_q (l_v, l_h) as 0 (-1, retracted / rear) or 1 (+1), then the belly
  contact (0, 1), then the command in force (0 forward .. 3 right);
* ``"raw"``: a ``Box`` (float32) of the continuous readings behind them: per leg
  force (f_v, f_h) in N, per leg position (l_v, l_h) in m, the belly force in N,
  then the command one-hot (4).

The command is part of the observation because ``reset(options={"command": ...})``
may change it between episodes (the ABM has one evaluation function per command).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium import spaces

from dacs_bus.params import parse
from dacs_bus.plugin import LevelInputs, load_plugin_class
from dacs_bus.readings import Readings
from services.abm.costs import StepCounter
from services.abm.reinforcement import ReinforcementWeights
from services.levels.gait_drive import GaitDriveLevel
from services.levels.locomotion import BodyCosts
from services.levels.progress import MODES

from deploy.run.deployment import Deployment, DeploymentError, RobotDecl, load_deployment

OBS_KINDS = ("quantized", "raw")
PAPER = Path(__file__).resolve().parents[1] / "paper.toml"
#: the quantized observation's sizes: force_q per leg pair, pos_q per leg pair, belly, command
QUANTIZED_NVEC = np.array([3] * 8 + [2] * 8 + [2] + [len(MODES)], dtype=np.int64)
RAW_SIZE = 8 + 8 + 1 + len(MODES)


def observation_space(kind: str) -> spaces.Space:
    if kind == "quantized":
        return spaces.MultiDiscrete(QUANTIZED_NVEC)
    if kind == "raw":
        return spaces.Box(-np.inf, np.inf, shape=(RAW_SIZE,), dtype=np.float32)
    raise ValueError(f"obs: expected one of {list(OBS_KINDS)}, got {kind!r}")


def action_space() -> spaces.MultiDiscrete:
    """One command per leg (Eq. 11): 0 hold, 1 v_ex, 2 v_rt, 3 h_ex, 4 h_rt."""
    return spaces.MultiDiscrete([5, 5, 5, 5])


def observe(sense: Readings, command: int, kind: str) -> np.ndarray:
    """The observation of ``kind`` from one tick's readings (layout in the module doc)."""
    if kind == "quantized":
        return np.array([q + 1 for pair in sense.force_q for q in pair]
                        + [(q + 1) // 2 for pair in sense.pos_q for q in pair]
                        + [int(sense.belly_contact), int(command)], dtype=np.int64)
    onehot = [1.0 if c == command else 0.0 for c in range(len(MODES))]
    return np.array([x for pair in sense.force for x in pair] + [x for pair in sense.pos for x in pair]
                    + [sense.belly_force] + onehot, dtype=np.float32)


def upside_down(sense: Readings) -> bool:
    """The body's up axis points below the horizon: it has flipped over."""
    return math.cos(sense.pose.roll) * math.cos(sense.pose.pitch) < 0.0


def terminal(sense: Readings) -> bool:
    """A state the robot cannot walk out of: it fell (``fallen``) or flipped over."""
    return bool(sense.fallen) or upside_down(sense)


def command_index(command) -> int:
    """A command by name ("forward", "backward", "left", "right") or index 0..3."""
    if isinstance(command, str) and command in MODES:
        return MODES.index(command)
    if isinstance(command, (int, np.integer)) and not isinstance(command, bool) and 0 <= command < len(MODES):
        return int(command)
    raise ValueError(f"command: expected one of {list(MODES)} (or 0..{len(MODES) - 1}), got {command!r}")


def task_robot(dep: Deployment, robot: str | None = None) -> RobotDecl:
    """The robot whose levels define the task: ``robot`` if named, else the first with
    levels; it needs a bottom level and a judge above it."""
    robots = [r for r in dep.robots if r.levels]
    pick = next((r for r in robots if r.name == robot), None) if robot else (robots[0] if robots else None)
    if pick is None:
        raise DeploymentError(f"{dep.path}: field 'robots': expected a robot "
                              f"{'named ' + repr(robot) + ' ' if robot else ''}with levels "
                              f"(robots with levels: {[r.name for r in robots]})")
    if pick.judge is None or pick.judge.plugin != "gait":
        raise DeploymentError(f"{dep.path}: robot {pick.name!r}: expected the gait drive (plugin 'gait') "
                              f"as the level above its bottom level, the judge of the task")
    params = load_plugin_class(pick.levels[0].plugin).Params
    if not (isinstance(params, type) and issubclass(params, BodyCosts)):
        raise DeploymentError(f"{dep.path}: robot {pick.name!r}: expected a bottom level whose parameters hold "
                              f"the body's costs (BodyCosts: plugin 'locomotion' or 'gait_script'), "
                              f"got plugin {pick.levels[0].plugin!r}")
    return pick


@dataclass(frozen=True)
class Task:
    """A robot's task: its body's costs (Eqs. 16, 17), Eq. 1's weights (unit weights for a
    bottom level without them, as ``gait_script``'s r_t) and its drive's parameters (Eq. 15)."""
    body: BodyCosts
    weights: ReinforcementWeights
    drive_params: dict

    @classmethod
    def from_robot(cls, decl: RobotDecl) -> "Task":
        body = parse(load_plugin_class(decl.levels[0].plugin).Params, decl.levels[0].params)
        return cls(body, getattr(body, "weights", ReinforcementWeights()), dict(decl.judge.params))

    def episode(self, command: int) -> "Episode":
        return Episode(self, command)


def deployment_file(deployment: str | Path | None = None) -> Deployment:
    """A deployment file (default ``deploy/paper.toml``); a relative path that does not
    exist from here is looked up in the repository."""
    path = Path(deployment) if deployment is not None else PAPER
    if not path.exists() and not path.is_absolute():
        alt = Path(__file__).resolve().parents[2] / path
        path = alt if alt.exists() else path
    return load_deployment(path)


def load_task(deployment: str | Path | None = None, robot: str | None = None) -> tuple[Deployment, Task]:
    """A deployment file (:func:`deployment_file`) and its robot's task."""
    dep = deployment_file(deployment)
    return dep, Task.from_robot(task_robot(dep, robot))


class Episode:
    """One episode of one robot under one command: the gait drive judges every
    tick (restarted at the episode's start, as at a gait switch), r_t is Eq. 1 of
    the body's r_e and r_s and the drive's r_g, and performed steps are costed as
    ``services.abm.costs`` (the cost of a step: the sum of -r_t since the last one)."""

    def __init__(self, task: Task, command: int):
        self.task, self.command = task, int(command)
        self.drive = GaitDriveLevel({**task.drive_params, "order": [MODES[self.command]]}, seed=0)
        self.steps = StepCounter()
        self.tick = 0

    def start(self, sense: Readings) -> None:
        """The episode's first readings: nothing to judge yet."""
        self.tick = 0
        self.drive.step(LevelInputs(tick=0, phase=0, sense=sense))

    def judge(self, sense: Readings) -> tuple[float, dict]:
        """The readings after one action: (reward r_t, info)."""
        self.tick += 1
        out = self.drive.step(LevelInputs(tick=self.tick, phase=0, sense=sense))
        body = self.task.body
        r_e, r_s, r_g = body.effort(sense), body.pain(sense), float(out.r_g_below)
        r_t = self.task.weights.total(r_e, r_g, r_s)   # Eq. 1, as the locomotion level's trace writes it
        performed = bool(out.performed_below)
        step = self.steps.feed(self.tick, self.command, r_t, performed)
        m = sense.motion
        info = {"cost": -r_t, "performed": performed, "r_g": r_g, "r_e": r_e, "r_s": r_s,
                "step_cost": None if step is None else step.cost,
                "motion": {"forward": m.forward, "lateral": m.lateral, "yaw": m.yaw},
                "command": MODES[self.command], "tick": self.tick}
        return r_t, info

"""The seam between the generic level runtime and a level plugin.

The runtime (bus or in-process) owns I/O; a plugin is pure logic.  Each tick
``t`` the runtime hands the plugin one :class:`LevelInputs` and publishes the
returned :class:`LevelOutputs`:

* ``inputs.sense``: the robot's world readings at tick t (after act(t-1));
* ``inputs.command`` / ``r_g`` / ``performed``: the command from the level
  above for tick t and its verdict on our last transition (Eq. 15);
* ``inputs.report_below``: the cost the level below reported for its
  transition into tick t (r_e, paper Fig. 2), ``None`` at the bottom;
* ``outputs.action``: the command for the level below (an int) or, at the
  bottom, the actuator action (one int per leg);
* ``outputs.r_g_below`` / ``performed_below``: our judgement of the level
  below's last transition;
* ``outputs.report``: our cost for the last transition (r_e of the level above).

Plugins are classes registered under the entry point group ``dacs.levels``
and constructed as ``cls(params: dict, seed: int)``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar

ENTRY_POINT_GROUP = "dacs.levels"


@dataclass(frozen=True)
class LevelInputs:
    tick: int
    phase: int
    sense: dict
    command: int | None = None
    r_g: float = 0.0
    performed: bool = False
    report_below: float | None = None
    verdicts: tuple = ()  # the above's verdict on the last transition for every command


@dataclass
class LevelOutputs:
    action: Any  # int command for the level below, or list[int] actuator action at the bottom
    r_g_below: float = 0.0
    performed_below: bool = False
    verdicts_below: tuple = ()  # our verdict on the below's last transition for each of its commands
    report: float = 0.0
    telemetry: dict = field(default_factory=dict)


class LevelPlugin(ABC):
    """What the runtime needs from a level. See ``services.levels.base`` for the
    richer base classes (adaptive ABM level, fixed level) most plugins extend."""

    #: names of the commands this level accepts from above (index = command id)
    commands: ClassVar[tuple[str, ...]] = ()
    #: True when the level learns (its state is checkpointed)
    adaptive: ClassVar[bool] = False
    #: True when the level's actions go to the world's actuators
    bottom: ClassVar[bool] = False
    #: columns of the per-tick telemetry row (the trace file's header)
    trace_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: dict, seed: int) -> None:
        self.params = dict(params)
        self.seed = int(seed)

    @abstractmethod
    def step(self, inputs: LevelInputs) -> LevelOutputs:
        """Advance one tick: judge the last transition, choose the next action."""

    def learn(self) -> None:
        """Called after :meth:`step`'s outputs are published: work that the level
        below need not wait for (a learner's update from the last transition), so
        that it overlaps the world's physics step. Both runners call it at the same
        point, so the trace is the same in one process or many."""

    def state_dict(self) -> dict:
        """Everything needed to resume exactly (msgpack-able)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""

    def policy(self, query: dict) -> dict:
        """Answer a ``policy`` query (evaluations, greedy actions)."""
        return {"adaptive": self.adaptive, "commands": list(self.commands)}


class PluginError(RuntimeError):
    """A level plugin that cannot be found or constructed."""


def available_plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def load_plugin_class(name: str) -> type[LevelPlugin]:
    eps = available_plugins()
    if name not in eps:
        raise PluginError(
            f"no level plugin {name!r} in entry point group {ENTRY_POINT_GROUP!r}; "
            f"installed: {sorted(eps)}"
        )
    cls = eps[name].load()
    if not (isinstance(cls, type) and issubclass(cls, LevelPlugin)):
        raise PluginError(f"entry point {name!r} -> {cls!r} is not a LevelPlugin subclass")
    return cls

"""The seam between the generic level runtime and a level plugin.

The runtime (bus or in-process) owns I/O; a plugin is pure logic. Each tick
``t`` the level's stepper (``dacs_bus.stepper``, the one lockstep every runner
uses) calls, in this order:

1. ``outputs = plugin.step(inputs)``, with :class:`LevelInputs`:

   * ``inputs.sense``: the robot's world readings at tick t (after act(t-1)),
     a :class:`dacs_bus.readings.Readings` (named fields, units documented);
   * ``inputs.command``: the command from the level above in force at tick t
     (the above chose it at tick t-1; ``None`` at tick 0 and at the top);
   * ``inputs.report_below``: the cost the level below reported for its
     transition into tick t-1 (r_e, paper Fig. 2), ``None`` at the bottom.

   It returns :class:`LevelOutputs`: ``action``, at the bottom the actuator
   action of tick t (one int per leg), else the command for the level below
   **at tick t+1** (an index into :attr:`LevelPlugin.actions`);
   ``r_g_below`` / ``performed_below`` / ``verdicts_below`` / ``goals_below``
   / ``potentials_below``, the judgement of the level below's transition into
   tick t (Eq. 15); ``report``, our cost for our transition into t (r_e of the
   level above). The runtime publishes them at once.

2. ``plugin.learn(judgement)``, once the level above's :class:`Judgement` of
   our transition into tick t is in (``None`` at the top, or when the above
   skipped the tick, e.g. after a restart): learning, and the telemetry that
   needed the judgement.

A command thus takes effect one tick after it is chosen, and a judgement
reaches the level below while it is already acting on the next tick. So each
tick's critical path is world -> bottom level -> world, however many levels
sit above (the levels above and the learning run while the world steps), and
both runners call the same methods in the same order: the same seed gives the
same trace in one process or many. ``dacs_bus.harness`` drives a plugin the
same way in a unit test.

Plugins are classes registered under the entry point group ``dacs.levels``
and constructed as ``cls(params: dict, seed: int)``. A deployment is checked
at load (``deploy.run.deployment``): a level's :attr:`~LevelPlugin.actions` must
be the :attr:`~LevelPlugin.commands` of the level below it.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar, NamedTuple

from .params import parse
from .readings import Readings

ENTRY_POINT_GROUP = "dacs.levels"


@dataclass(frozen=True)
class LevelInputs:
    tick: int
    phase: int
    sense: Readings  # the robot's readings at this tick (dacs_bus.readings)
    command: int | None = None  # in force at this tick (chosen by the above at tick - 1)
    report_below: float | None = None


@dataclass(frozen=True)
class Judgement:
    """The level above's verdict on a level's transition into tick t (Eq. 15).

    ``verdicts``, ``goals`` and ``potentials`` (where the above gives them) hold
    one entry per command of the judged level (index = command id): whether the
    transition performed that command, its goal reinforcement r_g (Eq. 15 with
    the judge's R_g), and the judge's shaping potential (Phi before, Phi after)
    of the transition for that command."""
    r_g: float = 0.0
    performed: bool = False
    verdicts: tuple[bool, ...] = ()
    goals: tuple[float, ...] = ()
    potentials: tuple[tuple[float, float], ...] = ()


@dataclass
class LevelOutputs:
    # the command for the level below at tick t+1 (an int); at the bottom, tick t's actuator action
    action: Any
    r_g_below: float = 0.0
    performed_below: bool = False
    verdicts_below: tuple = ()  # our verdict on the below's transition into t for each of its commands
    goals_below: tuple = ()  # r_g of that transition for each of its commands
    potentials_below: tuple = ()  # (Phi before, Phi after) of that transition for each of its commands
    report: float = 0.0
    telemetry: dict = field(default_factory=dict)


class LevelPlugin(ABC):
    """What the runtime needs from a level. ``services.abm.level.AdaptiveLevel`` is the
    richer base class of a learning level (an ABM)."""

    #: names of the commands this level accepts from above (index = command id)
    commands: ClassVar[tuple[str, ...]] = ()
    #: names of the commands this level sends to the level below (index = command id); they
    #: must be the below's ``commands``. Empty at the bottom (its actions go to the world)
    actions: ClassVar[tuple[str, ...]] = ()
    #: True when the level learns (its state is checkpointed)
    adaptive: ClassVar[bool] = False
    #: True when the level's actions go to the world's actuators
    bottom: ClassVar[bool] = False
    #: the plugin's declared parameters (a frozen dataclass, ``dacs_bus.params``; ``dacs params
    #: PLUGIN`` lists them); None: it takes none
    Params: ClassVar[type | None] = None
    #: columns of the per-tick telemetry row (the trace file's header)
    trace_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: Mapping | Any = None, seed: int = 0) -> None:
        #: the parsed parameters (an instance of :attr:`Params`), None when it declares none
        self.cfg = check_params(type(self), params)
        self.seed = int(seed)

    @abstractmethod
    def step(self, inputs: LevelInputs) -> LevelOutputs:
        """Act on tick t: judge the level below's last transition, choose the action."""

    def learn(self, judgement: Judgement | None) -> dict:
        """After :meth:`step`'s outputs went out, with the above's judgement of our
        transition into tick t: learn from it. Returns telemetry fields to add to
        tick t's trace row (those that needed the judgement)."""
        return {}

    def state_dict(self) -> dict:
        """Everything needed to resume exactly (msgpack-able)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""

    def policy(self, query: dict) -> dict:
        """Answer a ``policy`` query (evaluations, greedy actions)."""
        return {"adaptive": self.adaptive, "commands": list(self.commands)}


class TeamSense(NamedTuple):
    """The inputs of one tick of a level above several robots (``inputs.sense``)."""

    readings: dict[str, Readings]  # per robot, its readings at the tick
    gone: frozenset = frozenset()  # robots whose processes are gone (liveliness)


class PluginError(RuntimeError):
    """A level plugin that cannot be found or constructed."""


def available_plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def check_params(cls: type[LevelPlugin], params: Mapping | Any) -> Any:
    """``params`` (a deployment's table, or already an instance of ``cls.Params``) as
    ``cls.Params``; ValueError naming the field and what was expected. A plugin that
    declares no ``Params`` takes an empty table only."""
    if cls.Params is None:
        if params:
            raise ValueError(f"{sorted(params)[0]}: unknown parameter; {cls.__name__} takes none")
        return None
    return params if isinstance(params, cls.Params) else parse(cls.Params, params)


def build_plugin(name: str, params: Mapping | Any, seed: int) -> LevelPlugin:
    """The plugin registered as ``name``, its parameters parsed and handed over."""
    cls = load_plugin_class(name)
    return cls(check_params(cls, params), seed)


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

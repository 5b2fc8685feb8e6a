"""Drive a level plugin in a unit test: scripted inputs, no Zenoh, no PyBullet.

:class:`PluginHarness` runs a plugin in the very
:class:`~dacs_bus.stepper.LevelStepper` that ``dacs up`` and ``dacs run`` use
(tick order, inputs, outgoing messages, judgements), fed with readings,
commands, reports and judgements a test writes down tick by tick::

    from dacs_bus.harness import PluginHarness
    from dacs_bus.readings import Motion, Readings
    from services.levels.gait_drive import GaitDriveLevel

    h = PluginHarness(GaitDriveLevel({"order": ["forward"]}, seed=0))  # the top level
    forward = Readings(motion=Motion(forward=0.01))  # 1 cm forward per tick
    outs = [h.step(forward) for _ in range(3)]
    assert [o.performed_below for o in outs] == [False, False, True]  # 2 cm by tick 2
    assert h.sent[-1].down.performed                  # the cmd(2) the level below gets
    assert h.rows[-1]["judged"] == 0                  # tick 2's trace row

Per tick, :meth:`~PluginHarness.step` takes the readings (a
:class:`~dacs_bus.readings.Readings`, or a full readings map as the world
sends), the command in force (given by a level above: required from tick 1
on, an index or a name of the plugin's ``commands``) and the below's report of
the previous tick (a level with one below, from tick 1 on; None: it did not
come), and returns
the plugin's outputs. Then :meth:`~PluginHarness.learn` gives the above's
judgement of the tick (a :class:`~dacs_bus.plugin.Judgement` or the ``Cmd``
message that carries it; None: the above skipped the tick) and returns the
tick's trace row; the top level learns at once. ``sent`` holds each tick's
outgoing messages, ``rows`` the trace rows; :meth:`~PluginHarness.run` plays a
list of per-tick dicts (``sense``, ``command``, ``report_below``,
``judgement``, ``phase``).
"""
from __future__ import annotations

import os
from typing import Any, Iterable, Mapping

from .codec import Cmd, Report, Sense
from .level_core import LevelCore
from .plugin import Judgement, LevelOutputs, LevelPlugin
from .readings import Readings
from .stepper import LevelStepper, Stepped, judgement_of

EVENT_KEYS = frozenset({"sense", "command", "report_below", "judgement", "phase"})


class PluginHarness:
    """One plugin in its stepper. ``above``: a level above sends it commands and
    judgements (else it is the top); ``below``: it commands a level below (default:
    unless the plugin is a bottom level). ``out_dir``: write its trace and checkpoints
    there (default: nothing on disk)."""

    def __init__(self, plugin: LevelPlugin, above: bool = False, below: bool | None = None, robot: str = "r0",
                 level: str | None = None, out_dir: str | os.PathLike | None = None, checkpoint_every: int = 0):
        below = not plugin.bottom if below is None else bool(below)
        if below == plugin.bottom:
            raise ValueError(f"{type(plugin).__name__} is {'a' if plugin.bottom else 'no'} bottom level: "
                             f"below={below} does not fit")
        self.plugin, self.robot = plugin, robot
        core = LevelCore(plugin, robot, level or type(plugin).__name__, out_dir, checkpoint_every)
        self.stepper = LevelStepper(core, above="above" if above else None, below="below" if below else None)
        self.tick = 0 if core.last_tick is None else core.last_tick + 1  # the next tick to step
        self.phase = 0
        self.sent: list[Stepped] = []  # per tick stepped: its messages (``.down``, ``.report``) and outputs
        self.rows: list[dict] = []  # per tick learned: its trace row

    @property
    def above(self) -> bool:
        return not self.stepper.top

    @property
    def below(self) -> bool:
        return not self.stepper.bottom

    def step(self, sense: Readings | Mapping[str, Any], command: int | str | None = None,
             report_below: float | None = None, phase: int | None = None) -> LevelOutputs:
        """Step the next tick on these inputs (``phase``: from this tick on); its outputs."""
        st, t = self.stepper, self.tick
        if st.pending is not None:
            raise RuntimeError(f"tick {st.pending.tick} is not learned yet: call learn(judgement) first "
                               f"(learn() when the above skipped it)")
        if not self.above and command is not None:
            raise ValueError(f"tick {t}: the top level gets no command (above=False)")
        if self.above and t > 0 and command is None:
            raise ValueError(f"tick {t}: give the command in force, the one the level above chose at tick {t - 1}")
        if self.above and t == 0 and command is not None:
            raise ValueError("tick 0: no command is in force yet (the above's first, chosen at tick 0, is for tick 1)")
        if isinstance(command, str):
            if command not in self.plugin.commands:
                raise ValueError(f"command {command!r}: expected one of {list(self.plugin.commands)}")
            command = self.plugin.commands.index(command)
        if report_below is not None and not self.below:
            raise ValueError(f"tick {t}: a bottom level gets no report from below")
        if report_below is not None and t == 0:
            raise ValueError("tick 0: no report from below yet (its first is of tick 0, for tick 1)")
        if phase is not None:
            self.phase = int(phase)
        readings = sense if isinstance(sense, Readings) else Readings.from_wire(sense)
        report = None if report_below is None else Report(tick=t - 1, cost=float(report_below))
        stepped = st.step(Sense(tick=t, robot=self.robot, phase=self.phase, readings=readings), command, report)
        self.sent.append(stepped)
        self.tick = t + 1
        if st.top:  # nobody judges the top: it learns at once
            self.rows.append(st.learn(None).row)
        return stepped.outputs

    def learn(self, judgement: Judgement | Cmd | None = None) -> dict:
        """Learn the tick stepped from the above's judgement (or the ``cmd`` carrying it;
        None: the above skipped the tick); the tick's trace row."""
        if not self.above:
            raise RuntimeError("the top level learns at once, without a judgement (its rows are in .rows)")
        if self.stepper.pending is None:
            raise RuntimeError(f"no tick to learn: step tick {self.tick} first")
        if isinstance(judgement, Cmd):
            judgement = judgement_of(judgement)
        row = self.stepper.learn(judgement).row
        self.rows.append(row)
        return row

    def run(self, events: Iterable[Mapping[str, Any]]) -> list[tuple[LevelOutputs, dict]]:
        """Step (and learn) one tick per event; per tick its outputs and trace row."""
        out = []
        for i, ev in enumerate(events):
            if "sense" not in ev or not ev.keys() <= EVENT_KEYS:
                raise ValueError(f"events[{i}]: expected 'sense' and some of {sorted(EVENT_KEYS - {'sense'})}, "
                                 f"got {sorted(ev)}")
            o = self.step(ev["sense"], ev.get("command"), ev.get("report_below"), ev.get("phase"))
            out.append((o, self.rows[-1] if not self.above else self.learn(ev.get("judgement"))))
        return out

    def close(self) -> None:
        """Learn a pending tick without a judgement and close the files (with ``out_dir``)."""
        self.stepper.close()

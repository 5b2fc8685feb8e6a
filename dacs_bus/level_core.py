"""What every host of a level plugin does around ``plugin.step`` and
``plugin.learn``: the trace file, periodic and per-phase checkpoints, and
resume from a checkpoint.

Driven by the level's stepper (``dacs_bus.stepper``) in the bus runtime
(``level_runtime``), the in-process runner and the test harness, so they all
write byte-identical traces for the same seed.
"""
from __future__ import annotations

import csv
import logging
import os
from pathlib import Path

from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .plugin import Judgement, LevelInputs, LevelOutputs, LevelPlugin

log = logging.getLogger("dacs")


def format_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(round(v, 9))
    if isinstance(v, (list, tuple)):
        return " ".join(format_value(x) for x in v)
    return str(v)


class TraceWriter:
    """One CSV row per tick: ``tick,phase,<plugin.trace_fields>`` (appends on resume)."""

    def __init__(self, path: Path, fields: tuple[str, ...]):
        self.path, self.fields = Path(path), tuple(fields)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._f = open(self.path, "a", newline="", buffering=1 << 16)
        self._w = csv.writer(self._f, lineterminator="\n")
        if new:
            self._w.writerow(("tick", "phase") + self.fields)

    def write(self, tick: int, phase: int, row: dict) -> None:
        self._w.writerow([tick, phase] + [format_value(row.get(k, "")) for k in self.fields])

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


class LevelCore:
    """A plugin plus its files. ``out_dir=None`` keeps nothing on disk."""

    def __init__(self, plugin: LevelPlugin, robot: str, level: str, out_dir: str | os.PathLike | None,
                 checkpoint_every: int = 1000, resume: bool = True,
                 init_from: str | os.PathLike | None = None):
        self.plugin, self.robot, self.level = plugin, robot, level
        self.checkpoint_every = int(checkpoint_every)
        self.out = Path(out_dir) if out_dir is not None else None
        self.last_tick: int | None = None  # the last tick stepped *and* learned
        self.phase: int | None = None
        self._stepped: tuple[LevelInputs, LevelOutputs] | None = None  # awaiting finish()
        self.trace = None
        if self.out is not None:
            if resume and self.checkpoint_path.exists():
                self.restore(self.checkpoint_path)
            if plugin.trace_fields:
                self.trace = TraceWriter(self.out / "trace" / f"{robot}.{level}.csv", plugin.trace_fields)
        if init_from is not None and self.last_tick is None:
            # a fresh start from another run's learned state (``dacs up --init``): its
            # plugin state only; this run's own checkpoints, once written, take over
            self.restore(Path(init_from), plugin_only=True)

    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoints" / f"{self.robot}.{self.level}.ckpt"

    def restore(self, path: Path, plugin_only: bool = False) -> None:
        state, meta = load_checkpoint(path)
        try:
            self.plugin.load_state_dict(state["plugin"])
        except Exception as e:
            raise CheckpointError(f"{path}: field 'state.plugin': not loadable by "
                                  f"{type(self.plugin).__name__}: {e}") from None
        if plugin_only:
            log.info("%s.%s: starts from the learned state in %s", self.robot, self.level, path)
            return
        self.last_tick, self.phase = state.get("tick"), state.get("phase")
        log.info("%s.%s: resumed from %s at tick %s", self.robot, self.level, path, self.last_tick)

    def save(self, path: Path | None = None) -> None:
        if self.out is None or self.last_tick is None:
            return
        if self.trace is not None:
            self.trace.flush()
        save_checkpoint(path or self.checkpoint_path,
                        {"plugin": self.plugin.state_dict(), "tick": self.last_tick, "phase": self.phase},
                        {"robot": self.robot, "level": self.level, "plugin": type(self.plugin).__name__})

    def tick(self, inputs: LevelInputs) -> LevelOutputs:
        """The plugin's decision for this tick: publish it, then call :meth:`finish`."""
        if self._stepped is not None:
            raise RuntimeError(f"{self.robot}.{self.level}: tick {inputs.tick} stepped before tick "
                               f"{self._stepped[0].tick} was finished")
        if self.phase is not None and inputs.phase != self.phase and self.out is not None:
            # the learned state at the end of each phase, for figures and comparison
            self.save(self.out / "checkpoints" / f"{self.robot}.{self.level}.phase{self.phase}.ckpt")
        outputs = self.plugin.step(inputs)
        self._stepped = (inputs, outputs)
        return outputs

    def finish(self, judgement: Judgement | None) -> dict:
        """After the outputs went out, with the above's judgement of the tick: the
        plugin's learning, the tick's trace row (returned: the telemetry), then the
        periodic checkpoint."""
        inputs, outputs = self._stepped
        row = dict(outputs.telemetry)
        row.update(self.plugin.learn(judgement) or {})
        self._stepped = None
        self.last_tick, self.phase = inputs.tick, inputs.phase
        if self.trace is not None:
            self.trace.write(inputs.tick, inputs.phase, row)
        if self.checkpoint_every > 0 and (inputs.tick + 1) % self.checkpoint_every == 0:
            self.save()
        return row

    @property
    def pending(self) -> bool:
        """A tick stepped and not yet finished."""
        return self._stepped is not None

    def skip(self, tick: int, phase: int) -> None:
        """Mark a tick whose inputs were rejected as done (no step, no learning)."""
        self._stepped = None
        self.last_tick, self.phase = tick, phase

    def close(self) -> None:
        self.save()
        if self.trace is not None:
            self.trace.close()

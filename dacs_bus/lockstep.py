"""The deterministic lockstep tick (docs/design.md), as one reusable piece.

The world is the clock: it publishes ``sense(t)``; each level consumes what it
needs for tick ``t`` (``sense(t)``, the above's ``cmd(t-1)``, the below's
``report(t-1)``), publishes its outputs, then learns from the above's
``cmd(t)`` (order: ``dacs_bus.plugin``); the world steps once it has
``act(t)`` from every robot whose controller is alive.

:class:`TickInbox` holds the messages of each input *slot* by tick and says
when a tick's required inputs are all present. Messages of ticks already
processed are dropped (a resend after a restart is answered from the cache of
the last outputs, see ``level_runtime``), so every service handles every tick
at most once and in order: the same inputs in the same order give the same
learning trace, in one process or many.
"""
from __future__ import annotations

import time
from typing import Any, Iterable


class TickInbox:
    """Messages by (slot, tick), bounded to a window behind the newest tick."""

    def __init__(self, window: int = 64):
        self.window = window
        self._by_slot: dict[str, dict[int, Any]] = {}
        self.done_tick = -1  # ticks <= done_tick are finished and ignored

    def put(self, slot: str, tick: int, msg: Any) -> bool:
        """Store; return False for a message of a finished (or too old) tick."""
        if tick <= self.done_tick - (1 if slot == "report" else 0):
            return False
        box = self._by_slot.setdefault(slot, {})
        box[tick] = msg
        if len(box) > self.window:
            for old in sorted(box)[: len(box) - self.window]:
                del box[old]
        return True

    def get(self, slot: str, tick: int) -> Any:
        return self._by_slot.get(slot, {}).get(tick)

    def has(self, slot: str, tick: int) -> bool:
        return tick in self._by_slot.get(slot, {})

    def ready(self, tick: int, required: Iterable[tuple[str, int]]) -> bool:
        return all(self.has(slot, t) for slot, t in required)

    def ticks(self, slot: str) -> list[int]:
        return sorted(self._by_slot.get(slot, {}))

    def finish(self, tick: int) -> None:
        """Mark ``tick`` processed; drop everything at or before it (reports of
        ``tick`` itself are kept: the level above needs report(t) at t+1)."""
        self.done_tick = tick
        for slot, box in self._by_slot.items():
            keep_from = tick if slot == "report" else tick + 1
            for t in [t for t in box if t < keep_from]:
                del box[t]


class Deadline:
    """A wait that gives up after ``seconds`` (monotonic clock)."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.start = time.monotonic()

    def remaining(self) -> float:
        return self.seconds - (time.monotonic() - self.start)

    def expired(self) -> bool:
        return self.remaining() <= 0


def phase_at(phase_ticks: list[int], tick: int) -> int:
    """Index of the phase that ``tick`` belongs to (phases run back to back)."""
    start = 0
    for i, n in enumerate(phase_ticks):
        if tick < start + n:
            return i
        start += n
    return len(phase_ticks) - 1


def faults_at(phases, tick: int) -> list:
    """The scheduled faults to apply at ``tick``: those of the phase whose first tick it
    is (phases, with ``ticks`` and ``faults``, run back to back from tick 0), else none.
    The world service and the in-process runner both apply exactly these, before the
    levels read ``sense(tick)``."""
    start = 0
    for p in phases:
        if tick == start:
            return list(p.faults)
        if tick < start:
            break
        start += p.ticks
    return []

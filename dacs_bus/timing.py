"""Where a bus tick's time goes: timestamps of the lockstep's events.

Off unless the environment variable ``DACS_TIMING`` names a folder (processes
started by the supervisor inherit it). Then each process keeps
``(monotonic ns, event, tick)`` in memory and writes them to
``<folder>/<pid>.tsv`` at exit. Linux's monotonic clock is one clock for all
processes, so :func:`summarize` can line the events of the world and the
levels up per tick. ``dacs bench overhead --timeline`` uses it.
"""
from __future__ import annotations

import atexit
import os
import statistics
import time
from pathlib import Path

ENV = "DACS_TIMING"
_folder = os.environ.get(ENV)
ENABLED = bool(_folder)
_events: list[tuple[int, str, int]] = []


def mark(event: str, tick: int) -> None:
    """Note that ``event`` of ``tick`` happens now (a no-op unless enabled)."""
    if ENABLED:
        _events.append((time.monotonic_ns(), event, tick))


def _dump() -> None:
    if _events:
        path = Path(_folder) / f"{os.getpid()}.tsv"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(f"{t}\t{e}\t{k}\n" for t, e, k in _events))


if ENABLED:
    atexit.register(_dump)


def summarize(folder: str | os.PathLike, origin: str = "world.sense_out", skip: int = 100) -> dict:
    """Per event, the median and 90th percentile of its time after the tick's
    ``origin`` event (µs), over the ticks after the first ``skip``; events of a
    tick that happen more than once count at their first time."""
    first: dict[int, dict[str, int]] = {}
    for f in Path(folder).glob("*.tsv"):
        for line in f.read_text().splitlines():
            t, e, k = line.split("\t")
            first.setdefault(int(k), {}).setdefault(e, int(t))
    offsets: dict[str, list[float]] = {}
    ticks = sorted(first)
    for k in ticks[skip:]:
        ev = first[k]
        if origin not in ev:
            continue
        for e, t in ev.items():
            offsets.setdefault(e, []).append((t - ev[origin]) / 1000.0)
        nxt = first.get(k + 1, {}).get(origin)
        if nxt is not None:
            offsets.setdefault("next " + origin, []).append((nxt - ev[origin]) / 1000.0)
    out = {}
    for e, v in sorted(offsets.items(), key=lambda kv: statistics.median(kv[1])):
        v.sort()
        out[e] = {"median_us": round(statistics.median(v)), "p90_us": round(v[int(0.9 * (len(v) - 1))]),
                  "ticks": len(v)}
    return out

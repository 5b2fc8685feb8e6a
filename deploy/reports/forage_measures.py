"""What the forage bench and the forage report measure in a run's traces: meals per
1,000 ticks over a rolling window, the share of ticks each locomotion command was in
force, and the stretches a robot was stuck. Pure functions of tick lists and positions."""
from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Iterable, Mapping, Sequence

from services.levels.progress import MODES

COMMANDS = MODES  #: the locomotion commands by index, the navigators' ``action``
STUCK_TICKS = 1000   # a stuck episode: more than this many ticks without a meal ...
STUCK_RADIUS_M = 0.5  # ... within this distance of where it began
PLOT_WINDOW = 2000   # ticks of the rolling meal rate of the figures


def rolling_first(events: list[int], start: int, end: int, window: int, rate: float) -> int | None:
    """The first tick t in [start + window, end) at which the events (ticks) in
    (t - window, t] reach ``rate`` per 1,000 ticks, as ticks from ``start``."""
    need = rate * window / 1000.0
    ev = sorted(e for e in events if start <= e < end)
    j = 0
    for i, e in enumerate(ev):
        while ev[j] <= e - window:
            j += 1
        if e >= start + window and i - j + 1 >= need > 0:
            return e - start
    return None


def rolling_rate(events: Iterable[int], start: int, end: int, window: int,
                 step: int = 1) -> tuple[list[int], list[float]]:
    """Events (ticks) per 1,000 ticks over a trailing window: at each tick t of
    ``start + window, start + window + step, ...`` up to ``end``, the events in
    [t - window, t) times 1000 / window. Events outside [start, end) do not count;
    no point when the window is longer than the span."""
    if window < 1 or step < 1:
        raise ValueError(f"window {window}, step {step}: expected >= 1")
    ev = sorted(e for e in events if start <= e < end)
    ticks = list(range(start + window, end + 1, step))
    return ticks, [1000.0 * (bisect_left(ev, t) - bisect_left(ev, t - window)) / window for t in ticks]


def command_shares(actions: Mapping[int, object] | Iterable[tuple[int, object]], lo: int, hi: int,
                   names: Sequence[str] = COMMANDS) -> dict:
    """The share of the ticks in [lo, hi) each of ``names`` was in force: ``actions``
    maps a tick to an index into ``names`` (default: the locomotion commands the
    navigator sent, its trace's ``action``; :data:`COMMANDS`). Ticks without one
    (absent, None or '') or with one out of range do not count; the shares sum to 1
    (to rounding; all None without a counted tick)."""
    pairs = actions.items() if isinstance(actions, Mapping) else actions
    counts = [0] * len(names)
    for t, a in pairs:
        if lo <= t < hi and a not in (None, "") and 0 <= int(a) < len(names):
            counts[int(a)] += 1
    n = sum(counts)
    return {c: (round(k / n, 4) if n else None) for c, k in zip(names, counts)}


def stuck_stretches(meals: Iterable[int], positions: Mapping[int, Sequence[float]] | Sequence[Sequence[float]],
                    start: int, end: int, min_ticks: int = STUCK_TICKS,
                    radius_m: float = STUCK_RADIUS_M) -> list[tuple[int, int]]:
    """The stuck episodes of the ticks [start, end): stretches [a, b) of more than
    ``min_ticks`` ticks with no meal during which the body stays within ``radius_m``
    of where it was at the stretch's first tick.

    ``meals``: the ticks at which the robot ate; ``positions[t]``: the body's (x, y)
    at tick t (a mapping or a sequence indexed by tick; a tick without one, or None,
    neither extends nor ends a stretch). The ticks are cut, from ``start``, into
    maximal stretches: one begins at its first tick and ends before the first tick
    at which the body is farther than ``radius_m`` from where it began (the next
    stretch begins there) or before a meal (the next begins on the tick after);
    the last ends at ``end`` (a stretch cut off by the phase's end counts if it is
    already long enough). A body that walks up to an obstacle and is held there
    begins a new stretch within one tick's travel of ``radius_m`` of where it ends
    up, so its whole hold (less its last half metre of approach) counts.

    Why the body's displacement and not "no locomotion step": a robot held against
    a wall, or turning on the spot, still has its gait's legs moving, and the
    locomotion level, re-exploring, still performs a step now and then (a turn is
    a performed step of the left or right mode); so a stall in locomotion's
    ``performed`` misses the robot that goes nowhere while stepping. What the hunger
    drive needs is that the body gets somewhere, so the episode is defined on where
    it is. The scale: the forward trot makes about 9 cm a cycle of 4 ticks in the
    forage world, so 0.5 m is some 6 cycles (22 ticks) of walking, and 1,000 ticks
    within it is a body that has gone nowhere for 250 cycles without eating."""
    meal = set(meals)
    get = positions.get if isinstance(positions, Mapping) else (
        lambda t: positions[t] if 0 <= t < len(positions) else None)
    out: list[tuple[int, int]] = []
    first, anchor = None, None

    def close(stop: int) -> None:
        if first is not None and stop - first > min_ticks:
            out.append((first, stop))

    for t in range(start, end):
        if t in meal:
            close(t)
            first = anchor = None
            continue
        p = get(t)
        if p is None:
            continue
        if first is None:
            first, anchor = t, p
        elif math.hypot(p[0] - anchor[0], p[1] - anchor[1]) > radius_m:
            close(t)
            first, anchor = t, p
    close(end)
    return out


def stuck_episodes(meals: Iterable[int], positions, start: int, end: int, min_ticks: int = STUCK_TICKS,
                   radius_m: float = STUCK_RADIUS_M) -> int:
    """How many stuck episodes there are in [start, end) (:func:`stuck_stretches`)."""
    return len(stuck_stretches(meals, positions, start, end, min_ticks, radius_m))


def plot_window(total: int, window: int = PLOT_WINDOW) -> int:
    """The rolling window of the figures: ``window``, at most a quarter of the run."""
    return max(1, min(window, total // 4))

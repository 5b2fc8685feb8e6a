"""Who holds which food patch: the collective level's pure logic (no I/O, no clock).

A *patch* is a group of food items (indices into the world file's ``[food] items``). A
robot is *able* while its processes are alive and its faults reading is empty; only able
robots get patches. This is a fixed allocator in the spirit of Parker's ALLIANCE (1998):
a patch whose holder fails is taken over by a teammate, and a robot keeps what it holds
while nothing changes (no reshuffle, no oscillation). ALLIANCE's teammates grow impatient
with a task that makes no progress, and its holder acquiesces; here a dead robot's patches
are freed at once, and a crippled robot (``keeps``, decided by the level: see
:class:`~.level.CollectiveForaging`'s ``patience_ticks``) keeps its patches while it still
eats there, and gets no new ones.

:func:`allocate` (each tick):

1. patches held by a robot that is neither able nor in ``keeps`` are freed;
2. each free patch, in index order, goes to the able robot holding the fewest patches,
   the nearest one among those (distance to the patch's nearest item place), the first
   in the robots' order among equals: at the start this spreads the robots over the
   patches, later it is the take-over;
3. while one able robot holds two or more patches more than another, it hands over the
   patch nearest to the one with fewest (a robot that is able again, or new, gets a share).

:func:`choose_item` picks, among a robot's patches, the item it goes for.
"""
from __future__ import annotations

from typing import Sequence

Item = tuple[float, float, bool]  # (bearing rad, distance m, present), a robot's reading of one food item


def patch_distance(items: Sequence[Item], patch: Sequence[int]) -> float:
    """A robot's distance to a patch: to the nearest place of its items."""
    return min(items[i][1] for i in patch)


def allocate(robots: Sequence[str], able: dict[str, bool], items: dict[str, Sequence[Item]],
             patches: Sequence[Sequence[int]], held: Sequence[str | None],
             keeps: frozenset = frozenset()) -> list[str | None]:
    """The holder of each patch (None: nobody), from the holders before (see the module
    docstring). ``items[r]``: robot r's readings of the food items; ``keeps``: robots that
    are not able but keep what they hold."""
    order = {r: i for i, r in enumerate(robots)}
    ok = [r for r in robots if able.get(r, False)]
    out = [h if h in order and (able.get(h, False) or h in keeps) else None for h in held]
    if len(out) != len(patches):
        raise ValueError(f"{len(out)} holders for {len(patches)} patches")
    if not ok:
        return out
    dist = {r: [patch_distance(items[r], p) for p in patches] for r in ok}
    count = {r: out.count(r) for r in ok}
    for p, h in enumerate(out):
        if h is None:
            r = min(ok, key=lambda r: (count[r], dist[r][p], order[r]))
            out[p] = r
            count[r] += 1
    while True:
        hi = max(ok, key=lambda r: (count[r], -order[r]))
        lo = min(ok, key=lambda r: (count[r], order[r]))
        if count[hi] - count[lo] <= 1:
            return out
        p = min((p for p, h in enumerate(out) if h == hi), key=lambda p: (dist[lo][p], p))
        out[p] = lo
        count[hi] -= 1
        count[lo] += 1


def choose_item(mine: Sequence[int], items: Sequence[Item], last: int | None, clear_m: float) -> int | None:
    """The item a robot goes for among the items of its patches (``mine``); None if it
    holds none (it then seeks the nearest food, as alone).

    The last target while it is present; else the nearest present item; with none present,
    the place of one to wait by: the last target while the robot stands farther than
    ``clear_m`` from it, else the nearest place farther than that (standing on an eaten
    item's place would keep it from coming back), else the nearest."""
    if not mine:
        return None
    if last in mine and items[last][2]:
        return last
    present = [i for i in mine if items[i][2]]
    if present:
        return min(present, key=lambda i: (items[i][1], i))
    if last in mine and items[last][1] > clear_m:
        return last
    away = [i for i in mine if items[i][1] > clear_m]
    return min(away or list(mine), key=lambda i: (items[i][1], i))

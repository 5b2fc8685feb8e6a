"""Food items of a world (``[food]`` in the world file): where they lie, who eats them,
where they come back. Used by :class:`world.sim.Simulation` (its docstring, "Food").

An item is *present* or *eaten*. Once per tick, after the physics, every robot in the
simulation's order eats every present item whose centre lies within ``radius``
(horizontally) of its body centre; an eaten item stays away ``respawn_delay_ticks`` ticks
and then comes back: ``"same"``: where it was, as soon as no body centre is within
``radius`` of it; ``"random"``: at a spot drawn uniformly in ``region`` that is over
terrain, at least ``clearance`` from every wall and raised terrain (mesa, plateau, ramp), ``radius +
clearance`` from every body centre and ``2 * radius`` from every present item (up to
:data:`TRIES` draws a tick; if none fits, it tries again the next tick); ``"never"``: it
stays eaten. The draws come from a generator seeded by the simulation's seed, and its
state is part of :meth:`FoodState.state`, so a run repeats exactly for a seed.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from .terrain import Terrain, food_marker, place_food_marker
from .worldfile import Food

TRIES = 200              # random draws per item and tick before it waits for the next tick
_SEED_SALT = 0xF00D      # the food generator's seed is (simulation seed, this)
_GRID = 41               # points per side of the region scanned for a free spot at start


class FoodState:
    """The items of one simulation, their markers and the respawn generator."""

    def __init__(self, spec: Food, terrain: Terrain, seed: int, client: int, source: str):
        self.spec = spec
        self.terrain = terrain
        self.client = client
        self.pos: list[list[float]] = [list(xy) for xy in spec.items]
        self.present = [True] * len(self.pos)
        self.due = [0] * len(self.pos)       # tick from which an eaten item may come back
        self.eaten_now: list[list[int]] = []  # per body centre of the last eat(): the items it ate
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _SEED_SALT]))
        for i, (x, y) in enumerate(self.pos):
            if terrain.height_at(x, y) is None:
                raise ValueError(f"{source}: food.items[{i}]: expected a position over terrain, "
                                 f"got {[x, y]!r}")
        if spec.respawn == "random" and not self._region_has_room():
            raise ValueError(f"{source}: food.region: expected a region with room for an item "
                             f"(over terrain, {spec.clearance} m from walls and cliffs), "
                             f"got {list(spec.region)!r}")
        self.markers = [food_marker(client, spec.radius, spec.colour) for _ in self.pos]
        self.place_markers()

    def _region_has_room(self) -> bool:
        x0, x1, y0, y1 = self.spec.region
        for i in range(_GRID):
            for j in range(_GRID):
                x = x0 + (x1 - x0) * i / (_GRID - 1)
                y = y0 + (y1 - y0) * j / (_GRID - 1)
                if not self.terrain.blocked(x, y, self.spec.clearance):
                    return True
        return False

    # -- state (for Simulation.reset)
    def state(self) -> tuple:
        return (copy.deepcopy(self.pos), list(self.present), list(self.due),
                copy.deepcopy(self.rng.bit_generator.state))

    def restore(self, st: tuple) -> None:
        pos, present, due, rng = st
        self.pos, self.present, self.due = copy.deepcopy(pos), list(present), list(due)
        self.rng.bit_generator.state = copy.deepcopy(rng)
        self.place_markers()

    def place_markers(self) -> None:
        for i, body in enumerate(self.markers):
            x, y = self.pos[i]
            z = (self.terrain.height_at(x, y) or 0.0) if self.present[i] else None
            place_food_marker(self.client, body, x, y, z)

    # -- queries
    def items(self) -> list[tuple[float, float] | None]:
        """Per item: its (x, y) if present, None if eaten."""
        return [tuple(p) if ok else None for p, ok in zip(self.pos, self.present)]

    def nearest(self, x: float, y: float) -> tuple[float, float, float] | None:
        """(dx, dy, horizontal distance) from (x, y) to the nearest present item; None if none."""
        best = None
        for (fx, fy), ok in zip(self.pos, self.present):
            if ok:
                d = math.hypot(fx - x, fy - y)
                if best is None or d < best[2]:
                    best = (fx - x, fy - y, d)
        return best

    def places(self, x: float, y: float) -> list[tuple[float, float, bool]]:
        """Per item, in the world file's order: (dx, dy, present) from (x, y) to its place
        (where it lies, or where it was eaten)."""
        return [(fx - x, fy - y, ok) for (fx, fy), ok in zip(self.pos, self.present)]

    # -- per tick
    def eat(self, centres: list[tuple[float, float]], tick: int) -> list[int]:
        """Items eaten by each body centre (in order) on ``tick``; eaten items are due back
        at ``tick + respawn_delay_ticks``."""
        r = self.spec.radius
        counts = [0] * len(centres)
        self.eaten_now = [[] for _ in centres]
        for k, (x, y) in enumerate(centres):
            for i, (fx, fy) in enumerate(self.pos):
                if self.present[i] and math.hypot(fx - x, fy - y) <= r:
                    self.present[i] = False
                    self.due[i] = tick + self.spec.respawn_delay_ticks
                    counts[k] += 1
                    self.eaten_now[k].append(i)
        if any(counts):
            self.place_markers()
        return counts

    def respawn(self, centres: list[tuple[float, float]], tick: int) -> None:
        """Bring back the eaten items that are due (see the module docstring)."""
        sp = self.spec
        changed = False
        for i in range(len(self.pos)):
            if self.present[i] or sp.respawn == "never" or tick < self.due[i]:
                continue
            if sp.respawn == "same":
                fx, fy = self.pos[i]
                if all(math.hypot(fx - x, fy - y) > sp.radius for x, y in centres):
                    self.present[i] = True
                    changed = True
                continue
            x0, x1, y0, y1 = sp.region
            for _ in range(TRIES):
                x = float(self.rng.uniform(x0, x1))
                y = float(self.rng.uniform(y0, y1))
                if self.terrain.blocked(x, y, sp.clearance):
                    continue
                if any(math.hypot(x - cx, y - cy) <= sp.radius + sp.clearance for cx, cy in centres):
                    continue
                if any(ok and math.hypot(x - fx, y - fy) <= 2 * sp.radius
                       for (fx, fy), ok in zip(self.pos, self.present)):
                    continue
                self.pos[i] = [x, y]
                self.present[i] = True
                changed = True
                break
        if changed:
            self.place_markers()

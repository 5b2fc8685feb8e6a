"""After a tick's physics, for a :class:`~world.sim.Simulation`: who ate which food item
(:mod:`world.food`), who fell and when a fallen robot is put back, and the readings these
events add, with the rooms' (where the body and the food are on the world's map). A mixin
of :class:`~world.sim.Simulation`."""

from __future__ import annotations

import math

import pybullet as p

from . import sensors as S
from .robot_state import RobotState
from .worldfile import NO_ROOM


class FoodAndFalls:
    """Meals, falls and their readings (a mixin of :class:`~world.sim.Simulation`)."""

    # ------------------------------------------------------------ per-tick events
    def _events(self, robots: list[RobotState], was_fallen: list[bool]) -> None:
        """After a tick's physics and readings: falls, fall resets, food (module docstring,
        "Falls" and "Food"); adds their readings."""
        tick, after = self._tick, self.spec.falls.reset_after_ticks
        fell, reset = [], []
        for r, was in zip(robots, was_fallen):
            f = r.fallen and not was
            if f:
                r.fall_tick = tick
                r.falls_total += 1
            fell.append(f)
            reset.append(r.reset_mark)
            r.reset_mark = False
        back = [r for r in robots if after is not None and r.fallen and tick - r.fall_tick >= after]
        if back:
            exact = len(self._robots) == 1
            if exact:   # the only robot: restore the whole state saved at construction
                p.restoreState(self._state, physicsClientId=self.client)
            for r in back:
                self._restore_robot(r, body=not exact)
                reset[robots.index(r)] = True
            if exact and self.food is not None:
                self.food.place_markers()
        eaten = [0] * len(robots)
        if self.food is not None:
            centres = [(r.readings["pose"][0], r.readings["pose"][1]) for r in robots]
            eaten = self.food.eat(centres, tick)
            self.food.respawn(centres, tick)
        for k, r in enumerate(robots):
            r.food_total += eaten[k]
            self._add_events(r, r.readings, eaten=eaten[k], fell=fell[k], reset=reset[k],
                             ate=self.food.eaten_now[k] if self.food is not None else ())

    def _add_events(self, r: RobotState, readings: dict, eaten: int, fell: bool, reset: bool, ate=()) -> None:
        """The food smell and the food / fall readings of ``r`` (in place)."""
        x, y, yaw = readings["pose"][0], readings["pose"][1], readings["pose"][5]
        near = self.food.nearest(x, y) if self.food is not None else None
        if near is None:
            bearing, dist = 0.0, S.NO_FOOD_DISTANCE
        else:
            bearing, dist = S.wrap_angle(math.atan2(near[1], near[0]) - yaw), near[2]
        readings.update({
            "food_bearing": float(bearing), "food_distance": float(dist), "food_eaten": int(eaten),
            "food_eaten_total": int(r.food_total), "fell": bool(fell), "reset": bool(reset),
            "falls_total": int(r.falls_total),
        })
        if self.food is not None:
            self._add_item_readings(readings, x, y, yaw, ate)
        if self.spec.rooms:
            self._add_room_readings(readings, x, y, yaw)

    def _add_item_readings(self, readings: dict, x: float, y: float, yaw: float, ate) -> None:
        """Per food item (the world file's order): ``food_items`` [bearing, distance, present]
        to its place, and ``food_eaten_items``, the items ``r`` ate this tick (for levels that
        tell food items apart, e.g. a collective's patches)."""
        readings["food_items"] = [[float(S.wrap_angle(math.atan2(dy, dx) - yaw)), float(math.hypot(dx, dy)), bool(ok)]
                                  for dx, dy, ok in self.food.places(x, y)]
        readings["food_eaten_items"] = [int(i) for i in ate]

    def _add_room_readings(self, readings: dict, x: float, y: float, yaw: float) -> None:
        """Where on the world's map (worlds with rooms, for a level that plans a way through
        doorways, the smell going straight through walls): ``room`` of the body centre,
        ``doorways`` [bearing, distance, room a, room b] per doorway (the world file's order),
        ``food_room`` of the item ``food_distance`` measures."""
        spec = self.spec
        food_room = NO_ROOM
        if self.food is not None:
            present = [xy for xy in self.food.items() if xy is not None]
            if present:  # the first nearest, as FoodState.nearest picks it
                food_room = spec.room_at(*min(present, key=lambda f: math.hypot(f[0] - x, f[1] - y)))
        doors, room = [], spec.room_at(x, y)
        for d in spec.doorways:
            # the beacon: S.BEACON_BEYOND_M past the centre, into the room on the far side from the body
            side = 1.0 if room == d.rooms[0] else -1.0 if room == d.rooms[1] else 0.0
            bx = d.center[0] + side * S.BEACON_BEYOND_M * d.axis[0]
            by = d.center[1] + side * S.BEACON_BEYOND_M * d.axis[1]
            dx, dy = bx - x, by - y
            doors.append([float(S.wrap_angle(math.atan2(dy, dx) - yaw)), float(math.hypot(dx, dy)),
                          int(d.rooms[0]), int(d.rooms[1])])
        readings.update({"room": int(room), "doorways": doors, "food_room": int(food_room)})

    def food_items(self) -> list[tuple[float, float] | None]:
        """Per food item of the world file: its (x, y) if present, None while eaten."""
        self._check_open()
        return self.food.items() if self.food is not None else []

"""What ``dacs view`` logs to Rerun (https://rerun.io), from the bus's messages.

The geometry is pure (:func:`quaternion`, :func:`feet`, :func:`nearest_food`);
:class:`RerunLog` turns a robot's ``sense`` readings and a level's telemetry
into Rerun entities on the ``tick`` timeline (the world's tick), through a
``rerun.RecordingStream`` it is given (``deploy/commands/view.py`` opens it,
spawns the viewer or saves an ``.rrd``). Entities:

* ``world/<robot>``: the body's pose (Transform3D: position, and the
  orientation from roll, pitch, yaw); under it ``body`` (a box of the body's
  size, static) and ``feet`` (the four feet, placed from the actuator
  positions in the body frame, in the legs' colours);
* ``world/<robot>/path``: the body's track over the last :data:`PATH_POINTS`
  ticks (every :data:`PATH_EVERY` ticks);
* ``world/food/<robot>``: the food item nearest to the robot, as its smell
  places it (bearing and distance), in worlds with food; ``world/food/items``:
  every present item, where the world reports them (``food_items``);
* ``log/<robot>``: a line when the robot's failed actuators change, falls or
  eats;
* ``curves/<robot>/<level>/cost/<command>``: the mean cost of the command's
  last 20 performed steps (the level's ``progress``), each time it changes:
  the learning curves;
* ``curves/<robot>/<level>/<counter>``: each ``*_total`` counter of a level's
  telemetry (meals, falls), when it changes.
"""
from __future__ import annotations

import math
import time
from collections import deque
from typing import Any

import numpy as np

from dacs_bus.readings import Readings

from deploy.tools.top import parse_progress

BATCH_TICKS = 64  # ticks of poses sent at a time (and whatever is buffered after FLUSH_S)
FLUSH_S = 0.2  # the longest a tick waits in the buffer: the view lags the run by at most this
PATH_EVERY = 20  # ticks between the path's updates
PATH_POINTS = 2000  # ticks of track shown
# the quadruped's geometry (world.robot.QuadrupedParams' defaults; not imported: pybullet)
BODY_HALF = (0.20, 0.12, 0.02)
HIP = (0.14, 0.08)
V_STROKE = 0.04
CLEARANCE = 0.035
FOOT_HALF = (0.035, 0.035, 0.01)
LEG_SIGNS = ((1, -1), (1, 1), (-1, 1), (-1, -1))  # leg0 front right, leg1 front left, leg2 rear left, leg3 rear right
LEG_COLOURS = ((217, 51, 51), (51, 166, 51), (51, 89, 230), (230, 191, 26))  # as world.robot draws them


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll), PyBullet's Euler convention."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def feet(pos) -> list[tuple[float, float, float]]:
    """The feet's centres in the body frame from the actuator positions (l_v, l_h) per
    leg (m from stroke centre; l_v > 0 extended, l_h > 0 forward): at full extension the
    belly is ``CLEARANCE`` above the feet's soles (world/robot.py)."""
    out = []
    for (sx, sy), (lv, lh) in zip(LEG_SIGNS, pos):
        z = -BODY_HALF[2] - CLEARANCE + FOOT_HALF[2] + (V_STROKE / 2 - float(lv))
        out.append((sx * HIP[0] + float(lh), sy * HIP[1], z))
    return out


def nearest_food(x: float, y: float, yaw: float, bearing: float, distance: float):
    """World (x, y) of the food item the robot smells (None: no food present)."""
    if distance < 0:
        return None
    return (x + distance * math.cos(yaw + bearing), y + distance * math.sin(yaw + bearing))


def food_items(x: float, y: float, yaw: float, items) -> list[tuple[float, float]]:
    """World (x, y) of the present food items, from the readings' ``food_items``
    ((bearing, distance, present) per item)."""
    return [nearest_food(x, y, yaw, bearing, dist) for bearing, dist, present in items if present]


def _same_places(a, b, tol: float = 0.005) -> bool:
    """The same items within ``tol`` m (each robot's readings place them, rounded differently)."""
    return b is not None and len(a) == len(b) and all(abs(p[0] - q[0]) <= tol and abs(p[1] - q[1]) <= tol
                                                      for p, q in zip(a, b))


class RerunLog:
    """Logs one bus's robots and levels to a Rerun recording ``rec`` (``rr``: the module).

    A tick's pose and feet are buffered and sent as columns (``send_columns``),
    :data:`BATCH_TICKS` ticks at a time or at :meth:`flush`: one ``rec.log`` of
    an archetype costs 0.1-0.3 ms of Python, which at 160 ticks/s would take a
    good part of a core from the lockstep it watches. Everything else is logged
    when it changes."""

    def __init__(self, rr, rec, clock=time.monotonic):
        self.rr, self.rec, self.clock = rr, rec, clock
        self.robots: dict[str, dict] = {}
        self.last: dict[tuple, Any] = {}  # per curve, the value last logged
        self.items: list | None = None  # the food items last logged
        self.pending_since: float | None = None  # when the oldest buffered tick came
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _robot(self, robot: str) -> dict:
        st = self.robots.get(robot)
        if st is None:
            rr, rec = self.rr, self.rec
            rec.log(f"world/{robot}/body", rr.Boxes3D(half_sizes=[BODY_HALF], colors=[(140, 140, 150)],
                                                      fill_mode="solid"), static=True)
            rec.log(f"world/{robot}/feet", rr.Boxes3D.from_fields(half_sizes=[FOOT_HALF] * 4, colors=LEG_COLOURS,
                                                                  fill_mode="solid"), static=True)
            st = self.robots[robot] = {"path": deque(maxlen=PATH_POINTS // PATH_EVERY), "faults": None,
                                       "eaten": None, "falls": None, "food": None,
                                       "ticks": [], "translation": [], "quaternion": [], "feet": []}
        return st

    def sense(self, robot: str, tick: int, readings: dict) -> None:
        """A robot's readings after ``tick`` (a ``sense`` message's map); raises
        ``ReadingsError`` for invalid ones."""
        s = Readings.from_wire(readings)
        rr, rec = self.rr, self.rec
        st = self._robot(robot)
        p = s.pose
        st["ticks"].append(tick)
        st["translation"].append((p.x, p.y, p.z))
        st["quaternion"].append(quaternion(p.roll, p.pitch, p.yaw))
        st["feet"].extend(feet(s.pos))
        if self.pending_since is None:
            self.pending_since = self.clock()
        if len(st["ticks"]) >= BATCH_TICKS:
            self._send(robot, st)
        rec.set_time("tick", sequence=tick)
        if tick % PATH_EVERY == 0:
            st["path"].append((p.x, p.y, 0.005))
            if len(st["path"]) > 1:
                rec.log(f"world/paths/{robot}", rr.LineStrips3D([np.asarray(st["path"], dtype=np.float32)],
                                                                 radii=0.004, colors=[(120, 120, 120)]))
        food, prev = nearest_food(p.x, p.y, p.yaw, s.food_bearing, s.food_distance), st["food"]
        if food is None:
            if prev is not None:  # eaten, none present: gone from the view
                rec.log(f"world/food/{robot}", rr.Clear(recursive=False))
            st["food"] = None
        elif prev is None or not _same_places([food], [prev]):  # another item, or the first
            rec.log(f"world/food/{robot}", rr.Points3D([(food[0], food[1], 0.02)], radii=0.04,
                                                       colors=[(60, 200, 60)]))
            st["food"] = food
        items = food_items(p.x, p.y, p.yaw, s.food_items) if s.food_items else None
        if items is not None and not _same_places(items, self.items):
            self.items = items
            rec.log("world/food/items", rr.Points3D([(x, y, 0.02) for x, y in items] or [], radii=0.03,
                                                    colors=[(40, 140, 40)]))
        faults = sorted((int(leg), str(d)) for leg, d in s.faults)
        if faults != st["faults"]:
            text = "no failed actuator" if not faults else \
                "failed: " + ", ".join(f"leg{leg} {'vertical' if d == 'v' else 'horizontal'}" for leg, d in faults)
            if st["faults"] is not None or faults:
                rec.log(f"log/{robot}", rr.TextLog(text, level="WARN" if faults else "INFO"))
            st["faults"] = faults
        for key, n, what in (("eaten", s.food_eaten_total, "ate"), ("falls", s.falls_total, "fell")):
            if st[key] is not None and n > st[key]:
                rec.log(f"log/{robot}", rr.TextLog(f"{what} ({key} {n})", level="INFO"))
            st[key] = n

    def _send(self, robot: str, st: dict) -> None:
        rr, rec = self.rr, self.rec
        n = len(st["ticks"])
        if not n:
            return
        index = [rr.TimeColumn("tick", sequence=st["ticks"])]
        rec.send_columns(f"world/{robot}", indexes=index,
                         columns=rr.Transform3D.columns(translation=st["translation"], quaternion=st["quaternion"]))
        rec.send_columns(f"world/{robot}/feet", indexes=index,
                         columns=rr.Boxes3D.columns(centers=st["feet"]).partition([4] * n))
        for k in ("ticks", "translation", "quaternion", "feet"):
            st[k] = []

    def flush(self) -> None:
        """Send every buffered tick."""
        for robot, st in self.robots.items():
            self._send(robot, st)
        self.pending_since = None

    def pending_s(self) -> float:
        """Seconds since the oldest tick still buffered came (0: none)."""
        return 0.0 if self.pending_since is None else self.clock() - self.pending_since

    def telemetry(self, robot: str, level: str, tick: int, data: dict, names=None) -> None:
        """A level's telemetry row; ``names``: its commands' names (None: the progress line's)."""
        rr, rec = self.rr, self.rec
        rec.set_time("tick", sequence=tick)
        prog = data.get("progress")
        if isinstance(prog, str) and prog:
            pairs = parse_progress(prog)
            for i, (short, v) in enumerate(pairs):
                name = names[i] if names and len(names) == len(pairs) else short
                k = (robot, level, name)
                if v is not None and self.last.get(k) != v:
                    self.last[k] = v
                    rec.log(f"curves/{robot}/{level}/cost/{name}", rr.Scalars(v))
        for k, v in data.items():
            if k.endswith("_total") and isinstance(v, (int, float)) and not isinstance(v, bool) and \
                    self.last.get((robot, level, k)) != v:
                self.last[(robot, level, k)] = v
                rec.log(f"curves/{robot}/{level}/{k}", rr.Scalars(float(v)))

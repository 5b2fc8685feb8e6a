"""Sensor conventions, quantization (paper Eqs. 13-14) and thresholds.

Readings are taken at the end of a tick (after the last substep) and returned as a
plain dict per robot (msgpack-able); keys and units:

* ``force``  [[f_v, f_h] x 4 legs], N: contact force of the ground (or anything) on the
  foot, in the body frame. f_v along the vertical actuator's axis, body up: > 0 when the
  foot carries load. f_h along the body's forward axis (signed): a loaded foot that the
  leg pushes toward the rear feels the ground push it forward (f_h > 0).
* ``force_q`` Eq. 13: -1 if f < -d, +1 if f > d, else 0, with the dead band d =
  FORCE_DEADBAND_N = 0.5 N for f_v and FORCE_DEADBAND_H_N = 1.0 N for f_h. Measured over
  3,000 random ticks: 47.9 % of f_v are exactly 0 (foot in the air), 0.24 % lie in
  (0, 0.5] N (a foot resting unloaded weighs 0.49 N), loaded feet carry 2.6-9.9 N (5-95 %).
  |f_h| at the end of a tick is residual static friction: median 0.02 N, 90 % <= 1.0 N,
  99 % <= 2.9 N. With these dead bands a scripted gait's steady cycle (4 position
  states) shows 8-10 distinct (force_q, pos_q) states over 10 cycles (11-15 with 0.5 N
  for f_h); the raw ``force`` values are there for a level that quantizes otherwise.
* ``pos``  [[l_v, l_h] x 4], m: actuator position relative to its stroke centre;
  l_v > 0 extended (foot down), l_h > 0 toward the front; |l| <= half stroke.
* ``pos_q`` Eq. 14: +1 if l >= 0 (extended / front), else -1.
* ``belly_force`` N: sum of the normal forces on the underside of the body (contact
  points within BELLY_BAND_M of the belly plane); ``belly_contact``: any such point
  closer than CONTACT_DIST_M (touching the ground or anything else).
* ``motion`` [forward_m, lateral_m, yaw_change_rad] over the tick, in the heading frame
  at the tick start (lateral > 0 to the left, yaw > 0 counter-clockwise = left turn).
* ``pose`` [x, y, z, roll, pitch, yaw] (m, rad) at the end of the tick.
* ``work`` J: actuator work of the tick, sum over substeps and enabled actuators of
  |F_motor * v_joint| * dt (braking counts as well as driving).
* ``substance``: name of the substance region under the body centre, "ground" outside.
* ``wall_contact``: any part of the robot touching a wall.
* ``cliff_ahead``: a ray CLIFF_LOOKAHEAD_M ahead of the body centre finds no terrain
  within CLIFF_DROP_M below the feet.
* ``fallen``: the body dropped more than FALL_DROP_M below the terrain it last stood on,
  or below the world's floor_z; stays True until the robot is reset.
* ``faults``: [[leg, "v"|"h"], ...] currently disabled actuators.
* ``food_bearing`` rad, in [-pi, pi): the direction of the nearest food item (world file
  ``[food]``) from the body centre, relative to the body's heading (its forward axis
  projected on the ground), counter-clockwise > 0 (food to the left); raw, a level
  quantizes it as it needs. ``food_distance`` m: the horizontal distance from the body
  centre to that item's centre. With no food present (none in the world, or every item
  eaten and not back yet): ``food_distance`` = NO_FOOD_DISTANCE = -1.0 and
  ``food_bearing`` = 0.0 (no infinity: the readings go through msgpack and JSON).
  Eaten items do not smell. Taken after this tick's eating and respawning.
* ``food_eaten`` int: items this robot ate on this tick (its body centre came within the
  food radius of them; usually 0 or 1); ``food_eaten_total`` int: since construction or
  its last reset.
* ``fell`` bool: True on the tick ``fallen`` turned True (the tick of the fall, so the
  level whose action led there can take its pain); ``falls_total`` int: falls since
  construction or the robot's last reset.
* ``reset`` bool: True when these readings do not follow from the last tick's readings
  and action: the robot was put back at its start pose on this tick (world file
  ``[falls] reset_after_ticks`` ticks after a fall; its readings are then the settled
  start readings, ``fallen`` False), or ``Simulation.reset(..., mark=True)`` came before
  the step. A level skips learning the transition into a tick with ``reset``.
* ``room`` int, ``doorways``, ``food_room`` int (only in worlds with ``[[rooms]]``; raw, like
  ``food_bearing``): ``room`` the index (world file order) of the first room whose region
  holds the body centre (half-open: a point on a shared edge is in one room), -1 in none;
  ``doorways`` per ``[[doorways]]`` entry, in the file's order, [bearing rad, distance m,
  room_a, room_b]: the direction of the doorway's beacon from the body's heading in
  [-pi, pi), counter-clockwise > 0 (as ``food_bearing``), the horizontal distance from the
  body centre, and the indices of the two rooms it joins. The beacon lies BEACON_BEYOND_M
  past the doorway's centre, across it into the room on the far side from the body (at
  the centre when the body is in neither room): a level that walks to it walks through
  (to the centre itself, on the wall line, the bearing flips behind the body as it
  arrives, and a walker turns back); ``food_room`` the room of the
  item ``food_distance`` measures, -1 when no item is present or it lies in no room.
  Without rooms none of the three is sent (a level reads their defaults: -1, none, -1).

Work, ``python -m deploy.bench.physics --work`` (default parameters, flat ground, from the start
pose; J per tick):

* one or two legs moving in the air: swing one leg 0.030, swing a diagonal pair 0.041,
  lift one foot 0.051, lower it 0.057, lift a diagonal pair 0.086;
* loaded legs: drag one loaded leg with all four feet down 0.053-0.113 (the other feet
  slide sideways on their skids and the body yields, so this stays small), twist all
  four 0.112, push with a pair while the other pair is down 0.190, drag a diagonal pair
  0.360, stand up from the belly 0.849;
* scripted gait frames (mean over 5 cycles): forward 0.20-0.31, backward 0.18-0.33,
  turns 0.20-0.49 (frames with a stance pair pushing the body: 0.22-0.49; frames where
  one pair lands and the other lifts: 0.18-0.23);
* 4,000 ticks of random actions: quantiles 10/25/50/75/90 % = 0.016 / 0.051 / 0.115 /
  0.221 / 0.394.

Proposed ``DIFFICULT_WORK_J`` = 0.15 J: moving legs in the air (<= 0.09) is easy; moving
the body or several loaded legs (>= 0.18: every push or exchange frame of a gait, pair
drags, standing up) is difficult. Single loaded-leg drags (0.05-0.11) fall on the easy
side. A level that wants the clean forward/backward trot frames to count as easy and
only the worse moves as difficult could use 0.35 J instead.
"""

from __future__ import annotations

import math

FORCE_DEADBAND_N = 0.5       # N; |f_v| <= this reads 0 in force_q (Eq. 13)
FORCE_DEADBAND_H_N = 1.0     # N; |f_h| <= this reads 0 in force_q
CONTACT_DIST_M = 0.001       # m; a contact point this close counts as touching
BELLY_BAND_M = 0.005         # m; contact points this close to the belly plane are "belly"
CLIFF_LOOKAHEAD_M = 0.35     # m ahead of the body centre (0.15 m ahead of the nose)
CLIFF_DROP_M = 0.15          # m below the feet with no terrain = cliff ahead
FALL_DROP_M = 0.15           # m below the last terrain stood on = fallen
DIFFICULT_WORK_J = 0.15      # J per tick; see the module docstring
NO_FOOD_DISTANCE = -1.0      # m; food_distance when no food is present (food_bearing 0.0)
BEACON_BEYOND_M = 0.5        # m; a doorway's beacon lies this far past its centre, on the far side from the body


def quantize_force(f: float, deadband: float = FORCE_DEADBAND_N) -> int:
    """Eq. 13: -1 / 0 / +1 with a dead band of +-``deadband`` N for "zero"."""
    if f > deadband:
        return 1
    if f < -deadband:
        return -1
    return 0


def quantize_position(l: float) -> int:
    """Eq. 14: +1 if l >= 0 (extended / toward the front), -1 if l < 0."""
    return 1 if l >= 0.0 else -1


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def heading_motion(x0: float, y0: float, yaw0: float, x1: float, y1: float,
                   yaw1: float) -> list[float]:
    """[forward m, lateral m (left > 0), yaw change rad (CCW > 0)] of a move from pose 0 to
    pose 1, in the heading frame of pose 0."""
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = x1 - x0, y1 - y0
    return [c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw1 - yaw0)]

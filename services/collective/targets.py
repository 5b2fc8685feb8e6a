"""Commands that name a food item, and the readings a robot steers by under them.

The collective level commands each robot's drive with one of :data:`ITEM_COMMANDS`:
``seek_food`` (the nearest present item, as a robot alone forages) or ``item<k>`` (go to
food item k of the world file, the one its patch holds). The drive passes the command on
to the navigator, and both read the target with :func:`retarget`: the world's
``food_bearing`` / ``food_distance`` replaced by item k's (``food_items``).
"""
from __future__ import annotations

import dataclasses

MAX_ITEMS = 16
ITEM_COMMANDS = ("seek_food",) + tuple(f"item{k}" for k in range(MAX_ITEMS))
SEEK_FOOD = 0


def item_command(item: int | None) -> int:
    """The command for a target item (None: seek the nearest food)."""
    if item is None:
        return SEEK_FOOD
    if not 0 <= item < MAX_ITEMS:
        raise ValueError(f"food item {item}: expected 0..{MAX_ITEMS - 1}")
    return 1 + item


def target_item(command: int | None) -> int | None:
    """The item a command names (None: seek the nearest food)."""
    return None if not command else int(command) - 1


def retarget(sense, command: int | None, wait_m: float = 0.0):
    """``sense`` with ``food_bearing`` / ``food_distance`` those of the commanded item.

    An item that is not present reads as its place while farther than ``wait_m`` (the
    robot walks there) and as no food within it (the robot waits, turning in place, out
    of the way of the item's return). ``seek_food`` leaves ``sense`` as it is. A command
    naming an item the world does not have raises ValueError (the tick is rejected).
    """
    item = target_item(command)
    if item is None:
        return sense
    items = sense.food_items
    if item >= len(items):
        raise ValueError(f"command item{item}: the world reports {len(items)} food items")
    bearing, distance, present = items[item]
    if not present and distance <= wait_m:
        bearing, distance = 0.0, -1.0
    return dataclasses.replace(sense, food_bearing=bearing, food_distance=distance)

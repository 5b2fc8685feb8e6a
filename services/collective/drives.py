"""The hunger drive and the hand-written navigator under a collective level.

Both take :data:`~.targets.ITEM_COMMANDS` from above: ``seek_food`` is the plain
forager's behaviour (``hunger``, ``navigation_steer``), ``item<k>`` aims at food item k.
The drive passes its command on unchanged (the navigator's commands are the same) and
takes its shaping potential from the target's distance; the navigator steers by the
target (:func:`~.targets.retarget`). Without a level above (the same robots alone),
the drive seeks the nearest food, and the pair forages exactly as hunger over
navigation_steer does.
"""
from __future__ import annotations

from dacs_bus.plugin import LevelInputs, LevelOutputs

from ..levels.hunger import HungerDrive, HungerParams
from ..levels.navigators import SteerNavigator
from .targets import ITEM_COMMANDS, SEEK_FOOD, retarget


class ItemHunger(HungerDrive):
    """``hunger_items``: the hunger drive (performed when the robot ate anything), whose
    command names the food to seek."""

    commands = ITEM_COMMANDS
    actions = ITEM_COMMANDS
    trace_fields = HungerDrive.trace_fields + ("command", "ate")

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        command = SEEK_FOOD if inputs.command is None else int(inputs.command)
        self._target = retarget(inputs.sense, command)
        out = super().step(inputs)
        out.action = command
        out.telemetry.update(command=command, ate=list(inputs.sense.food_eaten_items))
        return out

    def potential(self, sense) -> float:
        return super().potential(getattr(self, "_target", sense))


WAIT_M = 0.5  # an eaten target item: walk to its place until this near, then wait there turning (out of its way)


class ItemSteerNavigator(SteerNavigator):
    """``navigation_steer_items``: the hand-written navigator (turn toward the target,
    then walk), steering by the commanded item."""

    commands = ITEM_COMMANDS

    def choose(self, sense, command: int = 0) -> int:
        return super().choose(retarget(sense, command, WAIT_M), command)


__all__ = ["ItemHunger", "ItemSteerNavigator", "HungerParams"]

"""The collective foraging level (``collective_forage``): one level above several robots'
hunger drives, deciding per tick which food item each robot goes for.

Its inputs each tick t are :class:`TeamSense`: every robot's readings at t (its faults,
its ``food_items``) and the robots whose processes are gone (their liveliness lost; none
in one process). It keeps who holds which patch (:func:`~.allocator.allocate`) and, per
robot, the item it goes for (:func:`~.allocator.choose_item`); its action is one command
per robot (:data:`~.targets.ITEM_COMMANDS`), in force at the robot's drive from t+1. It
is fixed (no learning): the paper's drives are fixed too, and what it decides is a
matter of the failure signals and distances, not of a cost to learn. A crippled robot
keeps its patches while it still eats there (``patience_ticks``; ALLIANCE's acquiescence),
then a teammate takes them over; a dead one's go at once. Its trace row:
per patch its holder, per robot whether it is able, the item it goes for and what it ate.
"""
from __future__ import annotations

from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin, TeamSense

from .allocator import allocate, choose_item
from .targets import ITEM_COMMANDS, MAX_ITEMS, item_command


@dataclass(frozen=True)
class CollectiveParams:
    robots: tuple[str, ...] = param((), "the robots it commands (from the deployment's [[collective]] table)")
    patches: tuple[tuple[int, ...], ...] = param((), "the food patches: each a list of food item indices "
                                                     "(the world file's [food] items)")
    clear_m: float = param(0.4, "waiting for an eaten item: stand at least this far from the place of one "
                                "(nearer, a robot keeps it from coming back), m", ge=0)
    patience_ticks: int = param(1000, "a crippled robot keeps its patches while it ate at one of them within "
                                     "this many ticks (counted from the fault at the latest); 0: it hands "
                                     "them over at once", ge=0)

    def __post_init__(self):
        if not self.robots:
            raise ValueError("robots: expected at least one robot")
        if not self.patches or any(not p for p in self.patches):
            raise ValueError(f"patches: expected a non-empty list of non-empty lists of item indices, "
                             f"got {[list(p) for p in self.patches]}")
        flat = [i for p in self.patches for i in p]
        if len(set(flat)) != len(flat) or not all(0 <= i < MAX_ITEMS for i in flat):
            raise ValueError(f"patches: expected distinct item indices 0..{MAX_ITEMS - 1}, got "
                             f"{[list(p) for p in self.patches]}")


class CollectiveForaging(LevelPlugin):
    Params = CollectiveParams
    commands = ()
    actions = ITEM_COMMANDS

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.robots = list(self.cfg.robots)
        self.held: list[str | None] = [None] * len(self.cfg.patches)
        self.target: dict[str, int | None] = {r: None for r in self.robots}
        self.crippled_since: dict[str, int | None] = {r: None for r in self.robots}
        self.last_meal: dict[str, int | None] = {r: None for r in self.robots}  # at one of its patches
        self.trace_fields = ("holders",) + tuple(f"{r}.{k}" for r in self.robots for k in ("able", "target", "ate"))

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        team: TeamSense = inputs.sense
        sense = team.readings
        n = 1 + max(i for p in self.cfg.patches for i in p)
        for r in self.robots:
            if len(sense[r].food_items) < n:
                raise ValueError(f"robot {r}: {len(sense[r].food_items)} food items in the readings, the patches "
                                 f"name item {n - 1}")
        able = {r: r not in team.gone and not sense[r].faults for r in self.robots}
        items = {r: sense[r].food_items for r in self.robots}
        self._meals(inputs.tick, sense)
        keeps = self._keeps(inputs.tick, team)
        self.held = allocate(self.robots, able, items, self.cfg.patches, self.held, keeps)
        row = {"holders": [self.robots.index(h) if h is not None else -1 for h in self.held]}
        commands = []
        for r in self.robots:
            mine = [i for p, h in zip(self.cfg.patches, self.held) if h == r for i in p]
            self.target[r] = choose_item(mine, items[r], self.target[r], self.cfg.clear_m)
            commands.append(item_command(self.target[r]))
            row.update({f"{r}.able": able[r], f"{r}.target": -1 if self.target[r] is None else self.target[r],
                        f"{r}.ate": list(sense[r].food_eaten_items)})
        return LevelOutputs(action=commands, telemetry=row)

    def _meals(self, t: int, sense: dict) -> None:
        """Each robot's last meal at one of the patches it holds (eaten on the tick before t)."""
        for r in self.robots:
            mine = {i for p, h in zip(self.cfg.patches, self.held) if h == r for i in p}
            if mine & set(sense[r].food_eaten_items):
                self.last_meal[r] = t

    def _keeps(self, t: int, team: TeamSense) -> frozenset:
        """The crippled robots (alive, faults) that still eat at their patches: their last
        meal there, or the fault, at most ``patience_ticks`` ago (ALLIANCE's acquiescence)."""
        keep = set()
        for r in self.robots:
            crippled = r not in team.gone and bool(team.readings[r].faults)
            if not crippled:
                self.crippled_since[r] = None
                continue
            if self.crippled_since[r] is None:
                self.crippled_since[r] = t
            since = max(self.crippled_since[r], self.last_meal[r] if self.last_meal[r] is not None else -1)
            if t - since < self.cfg.patience_ticks:
                keep.add(r)
        return frozenset(keep)

    def holdings(self) -> dict[str, list[int]]:
        """Per robot, the patches (indices) it holds."""
        return {r: [p for p, h in enumerate(self.held) if h == r] for r in self.robots}

    def state_dict(self) -> dict:
        return {"held": list(self.held), "target": [self.target[r] for r in self.robots],
                "crippled_since": [self.crippled_since[r] for r in self.robots],
                "last_meal": [self.last_meal[r] for r in self.robots]}

    def load_state_dict(self, state: dict) -> None:
        held, target = list(state["held"]), list(state["target"])
        if len(held) != len(self.cfg.patches) or len(target) != len(self.robots):
            raise ValueError(f"a checkpoint of {len(held)} patches and {len(target)} robots, expected "
                             f"{len(self.cfg.patches)} and {len(self.robots)}")
        self.held, self.target = held, dict(zip(self.robots, target))
        self.crippled_since = dict(zip(self.robots, state["crippled_since"]))
        self.last_meal = dict(zip(self.robots, state["last_meal"]))

"""The hunger drive: the instinct at the top of the foraging hierarchy (non-adaptive).

It always commands ``seek_food`` and judges the navigation level: the command
was performed on a transition in which the robot ate (the world's
``food_eaten`` reading); r_g = 0 then, else -R_g (Eq. 15), so the navigation
ABM's cost is the time it takes to eat. As a judge it may also send a shaping
potential, ``Phi = -food_distance / shaping_m`` (0 right after eating): the
navigation level adds ``w * (gamma * after - before)`` if its ``shaping`` is on. A
jump of the distance in one tick (an eaten item coming back nearer than the one
smelled) is no progress of the robot's: the potential stays continuous over it (an
offset, cleared at the next meal). Unchecked, each such jump handed the transition
in progress a reward of up to w * 1 m / shaping_m (hundreds: 0.2-3.8 m, 5-12 times
in 20,000 ticks), and the navigation level's calibration a gain it never walked.
"""
from __future__ import annotations

from dataclasses import dataclass

from dacs_bus.params import param
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin


@dataclass(frozen=True)
class HungerParams:
    R_g: float = param(1.0, "Eq. 15: r_g = -R_g for a tick without food", ge=0)
    shaping_m: float = param(0.01, "the potential's length scale, m: Phi = -distance / shaping_m (0.01: an "
                                          "approach of 1 cm is worth one tick of hunger, before the "
                                          "navigation level's weight)", gt=0)
    jump_m: float = param(0.1, "a change of the smell's distance larger than this in one tick is not the "
                               "robot's doing (an item came back nearer): no potential difference for it", gt=0)


class HungerDrive(LevelPlugin):
    Params = HungerParams
    commands = ()
    actions = ("seek_food",)
    trace_fields = ("performed", "r_g", "food_distance", "eaten_total", "falls_total", "x", "y", "report_below")

    def __init__(self, params: dict, seed: int) -> None:
        super().__init__(params, seed)
        self.last: int | None = None
        self.phi = 0.0
        self.offset = 0.0  # added to the potential since a jump of the smell's distance (continuity)

    def potential(self, sense) -> float:
        return 0.0 if sense.food_distance < 0 else -float(sense.food_distance) / self.cfg.shaping_m

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        sense, t = inputs.sense, inputs.tick
        performed, r_g, goals, pots = False, 0.0, (), ()
        phi = self.potential(sense)
        if self.last == t - 1 and not sense.reset:
            performed = sense.food_eaten > 0
            r_g = 0.0 if performed else -self.cfg.R_g
            if not performed and abs(phi + self.offset - self.phi) * self.cfg.shaping_m > self.cfg.jump_m:
                self.offset = self.phi - phi  # the nearest item changed (a respawn): no progress of the robot's
            goals, pots = (r_g,), ((self.phi, 0.0 if performed else phi + self.offset),)
        if performed or self.last != t - 1 or sense.reset:
            self.offset = 0.0  # an episode (meal to meal) starts at the potential itself
        self.last, self.phi = t, phi + self.offset
        rb = inputs.report_below
        row = {"performed": performed, "r_g": r_g, "food_distance": float(sense.food_distance),
               "eaten_total": int(sense.food_eaten_total), "falls_total": int(sense.falls_total),
               "x": float(sense.pose.x), "y": float(sense.pose.y),
               "report_below": "" if rb is None else rb}
        return LevelOutputs(action=0, r_g_below=r_g, performed_below=performed, verdicts_below=(performed,) if goals else (),
                            goals_below=goals, potentials_below=pots, report=0.0, telemetry=row)

    def state_dict(self) -> dict:
        return {"last": self.last, "phi": self.phi, "offset": self.offset}

    def load_state_dict(self, state: dict) -> None:
        self.last, self.phi = state["last"], float(state["phi"])
        self.offset = float(state.get("offset", 0.0))

"""dacs physics: the Digney & Gupta quadruped in PyBullet, usable without the bus.

>>> from world import Simulation
>>> sim = Simulation()                       # flat default world, one robot "r0"
>>> out = sim.step({"r0": [0, 0, 0, 0]})     # one action index per leg (ACTIONS)

Modules: ``robot`` (geometry, actuators, ACTIONS), ``sim`` (Simulation: ticks, faults,
reset), ``sensors`` (readings, Eqs. 13-14 quantization, thresholds, work figures),
``worldfile`` (WorldSpec, TOML world files), ``terrain`` (static bodies), ``render``
(TinyRenderer pictures, PNG), ``scripted_gaits`` (GAITS as data), ``food`` (food items:
eating, respawning), ``bench`` (``python -m world.bench``: speed, gaits, work),
``fault_survey`` (``python -m world.fault_survey``: what each fault leaves of the scripted
trots, docs/severe-fault.md). ``service`` wraps it for the bus.
"""

from .robot import ACTIONS, LEG_NAMES, QuadrupedParams
from .render import frame_strip, save_png
from .sensors import (DIFFICULT_WORK_J, FORCE_DEADBAND_H_N, FORCE_DEADBAND_N, quantize_force,
                      quantize_position)
from .sim import START_H, Simulation
from .worldfile import (PhysicsParams, WorldFileError, WorldSpec, bundled_world, load_world_file,
                        parse_world)

__all__ = [
    "ACTIONS", "LEG_NAMES", "QuadrupedParams", "Simulation", "START_H", "WorldSpec",
    "PhysicsParams", "WorldFileError", "load_world_file", "parse_world", "bundled_world",
    "DIFFICULT_WORK_J", "FORCE_DEADBAND_N", "FORCE_DEADBAND_H_N", "quantize_force",
    "quantize_position",
    "save_png", "frame_strip",
]

"""dacs physics: the Digney & Gupta quadruped in PyBullet, usable without the bus.

>>> from world import Simulation
>>> sim = Simulation()                       # flat default world, one robot "r0"
>>> out = sim.step({"r0": [0, 0, 0, 0]})     # one action index per leg (ACTIONS)

Modules: ``robot`` (geometry, actuators, ACTIONS), ``sim`` (Simulation: building the
world, ticks, faults, reset), with its parts by concern: ``actuation`` (the actuators'
trapezoidal references and motors), ``contact`` (substances, traction, foot friction:
``foot_friction`` and its C twin ``anchor_c``), ``events`` (meals, falls), ``sensing`` (a
robot's readings, the rays), ``robot_state`` (per-robot state); ``sensors`` (readings,
Eqs. 13-14 quantization, thresholds, work figures), ``worldfile`` (WorldSpec, TOML world
files), ``terrain`` (static bodies), ``render`` (TinyRenderer pictures, PNG),
``scripted_gaits`` (GAITS as data), ``food`` (food items: eating, respawning). ``service``
wraps it for the bus. Its benchmarks are in ``deploy/bench/`` (``physics``: speed, gaits,
work; ``fault_survey``: what each fault leaves of the scripted trots).
"""

from .robot import ACTIONS, LEG_NAMES, QuadrupedParams
from .render import frame_strip, save_png
from .sensors import (DIFFICULT_WORK_J, FORCE_DEADBAND_H_N, FORCE_DEADBAND_N, quantize_force,
                      quantize_position)
from .robot_state import START_H
from .sim import Simulation
from .worldfile import (PhysicsParams, WorldFileError, WorldSpec, bundled_world, load_world_file,
                        parse_world)

__all__ = [
    "ACTIONS", "LEG_NAMES", "QuadrupedParams", "Simulation", "START_H", "WorldSpec",
    "PhysicsParams", "WorldFileError", "load_world_file", "parse_world", "bundled_world",
    "DIFFICULT_WORK_J", "FORCE_DEADBAND_N", "FORCE_DEADBAND_H_N", "quantize_force",
    "quantize_position",
    "save_png", "frame_strip",
]

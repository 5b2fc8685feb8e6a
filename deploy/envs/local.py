"""The world of a deployment in this process, for the environments: a fresh
:class:`~world.Simulation` at every reset.

A fresh world rather than ``Simulation.reset``: the anchor-model friction reads
Bullet's contact cache, which a restored state lacks, so a reset world follows a
fresh one only to about 1e-6 m (measured over 300 random ticks), and its next
episode would depend on the last. Building one takes about 0.07 s (a 200-tick
episode: about 0.8 s). So an episode depends only on its actions, and the first
one repeats the start of ``dacs run`` on the same deployment exactly.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

from dacs_bus.readings import Readings


class LocalWorld:
    """Robots ``robots`` of the world file ``world_file`` (None: the default flat world);
    ``faults``: the actuators disabled from the start (``{"robot", "leg", "direction"}``)."""

    def __init__(self, world_file: str | None, robots: Sequence[str], faults: Sequence[Mapping] = ()):
        from world import load_world_file

        self.spec = load_world_file(world_file) if world_file else None
        self.robots = tuple(robots)
        self.faults = [dict(f) for f in faults]
        self.sim = None

    def reset(self, seed: int) -> dict[str, Readings]:
        from world import Simulation

        self.close()
        self.sim = Simulation(self.spec, robots=self.robots, seed=seed)
        for f in self.faults:
            self.sim.set_fault(f["robot"], f["leg"], f["direction"], f.get("disabled", True))
        return {r: Readings.from_wire(self.sim.readings(r)) for r in self.robots}

    def step(self, actions: Mapping[str, Sequence[int]]) -> dict[str, Readings]:
        """One tick; a robot without an action holds."""
        if self.sim is None:
            raise RuntimeError("step before reset: call reset() first")
        out = self.sim.step(actions)
        return {r: Readings.from_wire(out[r]) for r in self.robots}

    def render(self, robot: str):
        if self.sim is None:
            raise RuntimeError("render before reset: call reset() first")
        return self.sim.render(robot)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None

"""The collective level above the robots' drives: collective foraging (docs/collective.md,
"The collective level").

* :mod:`.allocator`: the pure logic, who holds which food patch (spread, take-over);
* :mod:`.targets`: the commands that name a food item, and the readings steered by;
* :mod:`.drives`: the hunger drive and the hand-written navigator that take those commands;
* :mod:`.level`: the collective level's plugin (its state, its trace); its lockstep, one
  tick on every robot's readings in process and on the bus, is ``dacs_bus.collective_runtime``.
"""

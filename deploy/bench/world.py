"""``dacs bench world``: physics speed, the anchor friction's cost, multi-robot
scaling, and the world over the bus against the physics alone and against a raw
Zenoh round trip, in one run.

One robot walking the scripted forward trot (:data:`world.scripted_gaits.GAITS`):

* ``bullet_physics_ticks_per_s``: in world/flat.toml (Bullet's own friction; the
  default world, so also ``physics_ticks_per_s``);
* ``anchor_physics_ticks_per_s``: in world/flat_anchor_no_traction.toml, the main
  job's world (``foot_contact = "anchor"``: the feet's friction is ours,
  :mod:`world.foot_friction`, computed in Python every substep);
  ``anchor_vs_bullet_ratio`` = anchor / bullet ticks/s;
* ``bus_ticks_per_s``: the world service (this process, world/flat.toml) in lockstep
  with a scripted bottom level in another process; ``bus_vs_physics_ratio`` = bus /
  bullet ticks/s; ``lockstep_overhead_us`` = the bus's tick minus the physics' tick
  (us), the bus's share of a tick;
* ``raw_rtt_us``: the floor of that share: a raw Zenoh round trip between this
  process and another, with the same session configuration as the services
  (:class:`~dacs_bus.config.BusConfig`, peers through one router, the services'
  scheduling hint), the same publisher options and messages of the same size (a
  sense with a real robot's readings out, an act back, msgpack packed and unpacked,
  not validated), each side answering from inside Zenoh's receive callback as the
  lockstep services do; mean over ``rounds x ticks/rounds`` round trips.
  ``overhead_vs_rtt`` = ``lockstep_overhead_us / raw_rtt_us``. Of the bus's tick,
  ``bus_physics_us`` went into :meth:`Simulation.step` (the world service's own
  clock) and ``bus_rest_us`` into everything else; the physics inside the bus run is
  slower than alone (``bus_physics_us`` against 1e6 / ``bullet_physics_ticks_per_s``)
  when the level's process and Zenoh's threads compete for the cores.
  ``rest_vs_rtt`` = ``bus_rest_us / raw_rtt_us``: the bus's share without that
  slow-down, from one measurement instead of the difference of two (steadier).

The four are measured in alternating rounds (physics, bus, raw; then the reverse
order; ...; within a round's physics, bullet and anchor take turns of a fifth of the
round's ticks each, from the start pose) and each is total ticks (or round trips) over
total time, so a change of the machine's load during the run weighs on all alike.
``robot_ticks_per_s``: robot-ticks/s with 1, 4 and 8 robots in one world (flat),
measured after the rounds; ``scaling_cost_ratio_8_vs_1``: cost per robot-tick at 8
robots / at 1.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import zenoh

from dacs_bus import keys
from dacs_bus.config import BusConfig, router_config
from dacs_bus.sched import short_slice

from deploy.run.netutil import free_port, stop_peer

ROOT = Path(__file__).resolve().parents[2]
BULLET_WORLD = "flat"
ANCHOR_WORLD = "flat_anchor_no_traction"  # the main job's (deploy/paper.toml)
PHYSICS_CHUNKS = 5  # per round, the two worlds' physics alternate this many times
TELEMETRY_EVERY = 10  # as a deployment's levels (deploy/run/deployment.py's default)

# The other end of the raw round trip: answers each sense with an act from inside
# Zenoh's receive callback (as the level runtime does), until it gets b"stop".
RAW_PONG = r"""
import json, sys, threading
import msgpack, zenoh
from dacs_bus.config import BusConfig
from dacs_bus.sched import short_slice
short_slice()
s = zenoh.open(BusConfig.from_dict(json.loads(sys.argv[1])).to_zenoh())
pub = s.declare_publisher("bench/raw/act", congestion_control=zenoh.CongestionControl.BLOCK,
                          reliability=zenoh.Reliability.RELIABLE, express=True)
done = threading.Event()
def cb(sample):
    data = sample.payload.to_bytes()
    if data == b"stop":
        done.set()
        return
    sense = msgpack.unpackb(data, raw=False)
    pub.put(msgpack.packb({"v": 1, "t": "act", "tick": sense["tick"], "robot": sense["robot"],
                           "action": [0, 0, 0, 0]}, use_bin_type=True))
sub = s.declare_subscriber("bench/raw/sense", zenoh.handlers.Callback(cb, indirect=False))
tok = s.liveliness().declare_token("bench/raw/alive")
short_slice()
done.wait()
tok.undeclare(); sub.undeclare(); pub.undeclare(); s.close()
"""


class _RawRoundTrip:
    """This process pings (sense out), a child pongs (act back); the next sense goes out
    from the callback that received the act, as the world service's next tick does."""

    def __init__(self, bus: BusConfig, readings: dict):
        self.readings = readings
        self.child = subprocess.Popen([sys.executable, "-c", RAW_PONG, json.dumps(bus.to_dict())], cwd=ROOT)
        short_slice()
        self.s = zenoh.open(bus.to_zenoh())
        self.pub = self.s.declare_publisher("bench/raw/sense", congestion_control=zenoh.CongestionControl.BLOCK,
                                            reliability=zenoh.Reliability.RELIABLE, express=True)
        self.done = threading.Event()
        self.last = 0
        self.sub = self.s.declare_subscriber("bench/raw/act", zenoh.handlers.Callback(self._on_act, indirect=False))
        short_slice()
        deadline = time.monotonic() + 30.0
        while not any(r.ok for r in self.s.liveliness().get("bench/raw/alive", timeout=0.5)):
            if time.monotonic() > deadline or self.child.poll() is not None:
                raise RuntimeError("the raw round trip's other end did not come up")
            time.sleep(0.05)

    def _sense(self, tick: int) -> None:
        self.pub.put(msgpack.packb({"v": 1, "t": "sense", "tick": tick, "robot": "r0", "phase": 0,
                                    "readings": self.readings, "resend": False}, use_bin_type=True))

    def _on_act(self, sample) -> None:
        tick = msgpack.unpackb(sample.payload.to_bytes(), raw=False)["tick"]
        if tick < self.last:
            self._sense(tick + 1)
        else:
            self.done.set()

    def run(self, n: int) -> float:
        """Seconds for ``n`` round trips in a row."""
        self.done.clear()
        self.last = n - 1
        t0 = time.perf_counter()
        self._sense(0)
        if not self.done.wait(60.0):
            raise RuntimeError("raw round trip: no answer")
        return time.perf_counter() - t0

    def close(self) -> None:
        stop_peer(self.s, self.child, self.pub, self.sub, self.pub)


def _trot(sim, ticks: int) -> float:
    """Seconds for ``ticks`` ticks of the forward trot from the start pose."""
    from world.scripted_gaits import GAITS

    gait = GAITS["forward"]
    sim.reset()
    t0 = time.perf_counter()
    for t in range(ticks):
        sim.step({"r0": gait[t % len(gait)]})
    return time.perf_counter() - t0


def _physics(n_robots: int, ticks: int) -> float:
    from world import Simulation
    from world.scripted_gaits import GAITS

    names = tuple(f"r{i}" for i in range(n_robots))
    sim = Simulation(robots=names)
    gait = GAITS["forward"]
    try:
        t0 = time.perf_counter()
        for t in range(ticks):
            sim.step({r: gait[t % len(gait)] for r in names})
        return n_robots * ticks / (time.perf_counter() - t0)
    finally:
        sim.close()


def _over_bus(bus: BusConfig, ticks: int, physics: list | None = None) -> float:
    """Seconds the world service's lockstep takes for ``ticks`` ticks (its own clock,
    tick 0 to the last; start-up excluded), in the default world; appends the seconds
    of it spent in the physics to ``physics``."""
    from world.scripted_gaits import GAITS
    from world.service import Phase, WorldService, WorldServiceSpec

    spec = {"kind": "level", "name": "r0.locomotion", "bus": bus.to_dict(), "log_level": "WARNING",
            "level": {"robot": "r0", "level": "locomotion", "plugin": "scripted",
                      "params": {"script": GAITS["forward"]}, "seed": 0, "telemetry_every": TELEMETRY_EVERY}}
    child = subprocess.Popen([sys.executable, "-m", "deploy.run.launch", json.dumps(spec)], cwd=ROOT)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            w = WorldService(WorldServiceSpec(phases=[Phase("bench", ticks)], out_dir=tmp,
                                              await_alive=[keys.alive("r0", "locomotion")]), bus)
            try:
                w.open()
                w.main()
            finally:
                w.on_stop()
                w.close()
            stats = json.loads((Path(tmp) / "world_stats.json").read_text())
            if not stats["finished"]:
                raise RuntimeError(f"the bus run stopped at tick {stats['ticks']} of {ticks}")
            if physics is not None:
                physics.append(stats["physics_s"])
            return stats["lockstep_wall_s"]
    finally:
        child.terminate()
        child.wait(timeout=10)


def bench_world(ticks: int = 2000, rounds: int = 4) -> dict:
    from world import Simulation, bundled_world, load_world_file

    per = max(100, ticks // rounds)
    port = free_port()
    router = zenoh.open(router_config(port).to_zenoh())
    bus = BusConfig(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
    sims = {name: Simulation(load_world_file(bundled_world(world)))
            for name, world in (("bullet", BULLET_WORLD), ("anchor", ANCHOR_WORLD))}
    raw = None
    try:
        for sim in sims.values():  # warm-up: the first ticks in a process run slower
            _trot(sim, 100)
        raw = _RawRoundTrip(bus, sims["bullet"].readings("r0"))
        raw.run(200)
        bus_physics: list[float] = []
        spent = dict.fromkeys(("bullet", "anchor", "bus", "raw"), 0.0)
        chunk = per // PHYSICS_CHUNKS

        def physics(rnd: int) -> None:  # the two worlds in turns of `chunk` ticks
            for j in range(PHYSICS_CHUNKS):
                for name in ("bullet", "anchor") if (rnd + j) % 2 == 0 else ("anchor", "bullet"):
                    spent[name] += _trot(sims[name], chunk)

        def over_bus(_rnd: int) -> None:
            spent["bus"] += _over_bus(bus, per, bus_physics)

        def rtt(_rnd: int) -> None:
            spent["raw"] += raw.run(per)

        order = [physics, over_bus, rtt]
        for rnd in range(rounds):
            for measure in order if rnd % 2 == 0 else order[::-1]:
                measure(rnd)
    finally:
        for sim in sims.values():
            sim.close()
        if raw is not None:
            raw.close()
        router.close()
    n, n_phys = rounds * per, rounds * PHYSICS_CHUNKS * chunk
    bullet, anchor, over_bus = n_phys / spent["bullet"], n_phys / spent["anchor"], n / spent["bus"]
    overhead_us = 1e6 * (spent["bus"] / n - spent["bullet"] / n_phys)
    in_bus_us = 1e6 * sum(bus_physics) / n  # the physics' tick inside the bus run
    rtt_us = 1e6 * spent["raw"] / n
    rt = {str(k): round(_physics(k, max(200, ticks // k)), 1) for k in (1, 4, 8)}
    return {"physics_ticks_per_s": round(bullet, 1), "bullet_physics_ticks_per_s": round(bullet, 1),
            "anchor_physics_ticks_per_s": round(anchor, 1), "anchor_vs_bullet_ratio": round(anchor / bullet, 3),
            "robot_ticks_per_s": rt, "scaling_cost_ratio_8_vs_1": round(rt["1"] / rt["8"], 3),
            "bus_ticks_per_s": round(over_bus, 1), "bus_vs_physics_ratio": round(over_bus / bullet, 3),
            "lockstep_overhead_us": round(overhead_us, 1), "raw_rtt_us": round(rtt_us, 1),
            "bus_physics_us": round(in_bus_us, 1), "bus_rest_us": round(1e6 * spent["bus"] / n - in_bus_us, 1),
            "overhead_vs_rtt": round(overhead_us / rtt_us, 3),
            "rest_vs_rtt": round((1e6 * spent["bus"] / n - in_bus_us) / rtt_us, 3), "ticks": n, "rounds": rounds}


def register(sub) -> None:
    from deploy.bench import add_bench

    add_bench(sub, "world", "world physics (anchor against Bullet friction) and the bus's share of a tick",
              lambda a: bench_world())

"""``dacs bench bus``: one lockstep tick round trip between two processes.

*dacs*: this process is a world-like :class:`~dacs_bus.service.Service` that
publishes ``sense(t)`` and waits for ``act(t)``; the other process is a real
:class:`~dacs_bus.level_runtime.LevelService` hosting the scripted controller
plugin. *raw*: the same exchange (the same msgpack messages, packed and unpacked, no
validation) between two hand-written zenoh-python sessions, the echo
publishing from a worker thread fed by the subscriber callback (the shape any
service must have so as not to stall Zenoh's receive thread). Both through the same router, peers linking directly.

Both pairs are up at once and their round trips alternate (raw, dacs, dacs,
raw, ...), so the two samples see the same load: on a shared 2-core machine
the load changes within seconds, and two back-to-back phases gave ratios from
0.6 to 5 for the same code.
"""
from __future__ import annotations

import json
import queue
import subprocess
import sys
import time

import msgpack
import numpy as np
import zenoh

from dacs_bus import keys
from dacs_bus.codec import Act, Sense, encode
from dacs_bus.config import BusConfig, router_config
from dacs_bus.readings import Readings
from dacs_bus.service import Service

from ..netutil import free_port, stop_peer

# a full, valid set (a level rejects incomplete readings, and the reject path is cheaper)
READINGS = Readings(force=((1.0, 0.0),) * 4, force_q=((1, 0),) * 4, pos=((0.01, 0.01),) * 4, work=0.5).to_wire()

RAW_ECHO = r"""
import sys, json, queue, threading, msgpack, zenoh
conf = zenoh.Config()
for k, v in json.loads(sys.argv[1]).items():
    conf.insert_json5(k, json.dumps(v))
s = zenoh.open(conf)
pub = s.declare_publisher("bench/raw/act", congestion_control=zenoh.CongestionControl.BLOCK, express=True)
q = queue.SimpleQueue()
sub = s.declare_subscriber("bench/raw/sense", lambda smp: q.put(smp.payload.to_bytes()))
tok = s.liveliness().declare_token("bench/raw/alive")
while True:
    data = q.get()
    if data == b"stop":
        break
    sense = msgpack.unpackb(data)
    pub.put(msgpack.packb({"v": 1, "t": "act", "tick": sense["tick"], "robot": sense["robot"],
                           "action": [0, 0, 0, 0]}))
tok.undeclare(); sub.undeclare(); pub.undeclare(); s.close()
"""


def _percentiles(us: list[float]) -> tuple[float, float]:
    a = np.asarray(us)
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def _wait_token(session: zenoh.Session, key: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(r.ok for r in session.liveliness().get(key, timeout=0.5)):
            return
        time.sleep(0.05)
    raise RuntimeError(f"benchmark peer {key} did not come up")


class _Dacs:
    """This process as a world-like Service; the other a LevelService (scripted)."""

    def __init__(self, port: int):
        bus = BusConfig(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
        spec = {"kind": "level", "name": "bench.ctl", "bus": bus.to_dict(), "log_level": "WARNING",
                "level": {"robot": "bench", "level": "ctl", "plugin": "scripted", "params": {}, "seed": 0}}
        self.child = subprocess.Popen([sys.executable, "-m", "deploy.launch", json.dumps(spec)])
        self.svc = Service("bench.world", bus)
        self.svc.open()
        self.svc.subscribe(keys.act("bench"), Act)
        self.pub = self.svc.publisher(keys.sense("bench"))

    def ready(self) -> None:
        _wait_token(self.svc.session, keys.alive("bench", "ctl"))

    def round_trip(self, t: int) -> float:
        t0 = time.perf_counter()
        self.pub.put(encode(Sense(tick=t, robot="bench", phase=0, readings=READINGS)))
        while True:
            item = self.svc.inbox.get(timeout=5.0)
            if item[1].tick == t:
                break
        return (time.perf_counter() - t0) * 1e6

    def rejects(self) -> int:
        """Messages the level rejected (a valid run has none)."""
        for rep in self.svc.session.get(keys.health("bench.ctl"), timeout=2.0):
            if rep.ok:
                return int(msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)["rejects_total"])
        raise RuntimeError("bench.ctl did not answer its health query")

    def close(self) -> None:
        self.svc.close()
        self.child.terminate()
        self.child.wait(timeout=10)


class _Raw:
    """Two hand-written zenoh-python sessions with zenoh's default transport."""

    def __init__(self, port: int):
        bus = BusConfig(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
        conf = {"mode": "peer", "scouting/multicast/enabled": False, "connect/endpoints": bus.connect,
                "listen/endpoints": bus.listen}
        self.child = subprocess.Popen([sys.executable, "-c", RAW_ECHO, json.dumps(conf)])
        self.s = zenoh.open(bus.to_zenoh())
        self.q: queue.SimpleQueue = queue.SimpleQueue()
        self.sub = self.s.declare_subscriber("bench/raw/act", lambda smp: self.q.put(smp.payload.to_bytes()))
        self.pub = self.s.declare_publisher("bench/raw/sense", congestion_control=zenoh.CongestionControl.BLOCK,
                                            express=True)

    def ready(self) -> None:
        _wait_token(self.s, "bench/raw/alive")

    def round_trip(self, t: int) -> float:
        t0 = time.perf_counter()
        self.pub.put(msgpack.packb({"v": 1, "t": "sense", "tick": t, "robot": "bench", "phase": 0,
                                    "readings": READINGS}))
        msgpack.unpackb(self.q.get(timeout=5.0))
        return (time.perf_counter() - t0) * 1e6

    def close(self) -> None:
        stop_peer(self.s, self.child, self.pub, self.sub)


def bench_bus(n: int = 2000, warmup: int = 200) -> dict:
    port = free_port()
    router = zenoh.open(router_config(port).to_zenoh())
    pairs = []
    try:
        pairs = [_Raw(port), _Dacs(port)]
        for p in pairs:
            p.ready()
        times: tuple[list, list] = ([], [])
        for t in range(n + warmup):
            order = (0, 1) if t % 2 == 0 else (1, 0)  # neither always goes first
            for i in order:
                us = pairs[i].round_trip(t)
                if t >= warmup:
                    times[i].append(us)
        raw, dacs = times
        rejects = pairs[1].rejects()
    finally:
        for p in pairs:
            p.close()
        router.close()
    d50, d99 = _percentiles(dacs)
    r50, r99 = _percentiles(raw)
    return {"dacs_p50_us": round(d50, 1), "dacs_p99_us": round(d99, 1), "raw_p50_us": round(r50, 1),
            "raw_p99_us": round(r99, 1), "ratio_p50": round(d50 / r50, 3), "round_trips": n,
            "level_rejects": rejects}


def register(sub) -> None:
    from . import add_bench

    sp = add_bench(sub, "bus", "bus round trip: dacs services against bare zenoh-python",
                   lambda a: bench_bus(n=a.n))
    sp.add_argument("--n", type=int, default=2000, help="round trips")

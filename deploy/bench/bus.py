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

The cost of security (``deploy/security/__init__.py``), in the same alternation: *tls*,
the dacs pair on mutual-TLS links (its own router, no ACL); *auth*, as ``dacs up``
runs: mutual TLS and the run's ACL in every session (peers linking directly);
*routed*, the alternative of confining at the router alone: mutual TLS, both
services clients of a router that applies the ACL. Ratios against the plain dacs
pair: ``tls_vs_plain_p50``, ``auth_vs_plain_p50``, ``routed_vs_plain_p50``; the ACL's
own cost, *auth* against *tls*: ``acl_vs_tls_p50``.
``--lockstep TICKS``: the paper lockstep secured against plain (:func:`bench_lockstep`).
"""
from __future__ import annotations

import json
import queue
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import numpy as np
import zenoh

from dacs_bus import keys
from dacs_bus.codec import Act, Sense, encode
from dacs_bus.config import BusConfig, router_config
from dacs_bus.readings import Readings
from dacs_bus.service import Service

from deploy.run.netutil import free_port, stop_peer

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


# a router in a process of its own (as the supervisor's is), until its stdin closes
ROUTER = r"""
import json, sys, zenoh
from dacs_bus.config import BusConfig
s = zenoh.open(BusConfig.from_dict(json.loads(sys.argv[1])).to_zenoh())
print("up", flush=True)
sys.stdin.read()
s.close()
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
    """This process as a world-like Service; the other a LevelService (scripted).
    With ``creds`` (:func:`_bench_credentials`), both join as a secured run's services:
    ``acl`` (their sessions apply the run's ACL), ``mode`` ("client": through the router)."""

    def __init__(self, port: int, creds=None, acl: bool = True, mode: str = "peer"):
        bus = BusConfig(mode=mode, connect=[f"tcp/127.0.0.1:{port}"])
        child_bus, own_bus, self.tool_bus, credential = bus, bus, bus, None
        if creds is not None:
            from deploy import security

            acl_file = creds.acl_file if acl and mode == "peer" else None
            credential = str(creds.service("bench.ctl"))
            child_bus = security.secure_bus(bus, security.load_credential(credential), acl_file)
            own_bus = security.secure_bus(bus, security.load_credential(creds.service("bench.world")), acl_file)
            self.tool_bus = security.secure_bus(bus, security.load_credential(creds.tool), acl_file)
        spec = {"kind": "level", "name": "bench.ctl", "bus": child_bus.to_dict(), "log_level": "WARNING",
                "level": {"robot": "bench", "level": "ctl", "plugin": "scripted", "params": {}, "seed": 0},
                "credential": credential}
        self.child = subprocess.Popen([sys.executable, "-m", "deploy.run.launch", json.dumps(spec)])
        self.svc = Service("bench.world", own_bus)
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
        """Messages the level rejected (a valid run has none), asked as ``dacs ps`` asks:
        with the tool's credential (the world's reads no health)."""
        with zenoh.open(self.tool_bus.to_zenoh()) as s:
            for _ in range(10):  # a fresh session learns of the queryable within moments
                for rep in s.get(keys.health("bench.ctl"), timeout=1.0):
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


def _bench_credentials(folder):
    """A secured run of the bench's two services (deploy/security/__init__.py): bench.world puts
    sense, bench.ctl (the bottom level of robot "bench") puts act."""
    from types import SimpleNamespace

    from deploy import security

    plans = [SimpleNamespace(name="bench.ctl", kind="level", alive_key=keys.alive("bench", "ctl"),
                             spec={"level": {"robot": "bench", "level": "ctl", "below": None}}),
             SimpleNamespace(name="bench.world", kind="world", alive_key=keys.world_alive("benchworld"),
                             spec={"world": {"name": "benchworld", "robots": ["bench"]}})]
    return security.make_credentials(folder, security.grants(plans, ["bench"]))


def _open_routers(creds) -> tuple[list, list, dict]:
    """Four routers: plain, mutual TLS, mutual TLS with the ACL, and the same in a process
    of its own (the routed pair crosses it, as a supervisor's); (sessions, processes, ports)."""
    import dataclasses

    from deploy import security

    ports = {k: free_port() for k in ("plain", "tls", "acl", "routed")}
    tls = dataclasses.replace(security.secure_bus(router_config(ports["tls"]), creds.router, None),
                              connect_timeout_ms=None)
    confs = [router_config(ports["plain"]), tls, security.router_bus(router_config(ports["acl"]), creds)]
    proc = subprocess.Popen([sys.executable, "-c", ROUTER,
                             json.dumps(security.router_bus(router_config(ports["routed"]), creds).to_dict())],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    if proc.stdout.readline().strip() != "up":
        raise RuntimeError("the benchmark's routed router did not start")
    return [zenoh.open(c.to_zenoh()) for c in confs], [proc], ports


def bench_bus(n: int = 2000, warmup: int = 200, secure: bool = True) -> dict:
    import tempfile

    names = ["raw", "dacs"] + (["tls", "auth", "routed"] if secure else [])
    with tempfile.TemporaryDirectory() as tmp:
        creds = _bench_credentials(Path(tmp) / "security") if secure else None
        procs = []
        if secure:
            routers, procs, ports = _open_routers(creds)
        else:
            ports = {"plain": free_port()}
            routers = [zenoh.open(router_config(ports["plain"]).to_zenoh())]
        pairs = []
        try:
            pairs = [_Raw(ports["plain"]), _Dacs(ports["plain"])]
            if secure:
                pairs += [_Dacs(ports["tls"], creds, acl=False), _Dacs(ports["acl"], creds),
                          _Dacs(ports["routed"], creds, mode="client")]
            for p in pairs:
                p.ready()
            times: list[list] = [[] for _ in pairs]
            for t in range(n + warmup):
                k = t % len(pairs)  # none always goes first
                for i in list(range(k, len(pairs))) + list(range(k)):
                    us = pairs[i].round_trip(t)
                    if t >= warmup:
                        times[i].append(us)
            rejects = {name: p.rejects() for name, p in zip(names, pairs) if isinstance(p, _Dacs)}
        finally:
            for p in pairs:
                p.close()
            for r in routers:
                r.close()
            for proc in procs:
                proc.stdin.close()
                proc.wait(timeout=10)
    pct = {name: _percentiles(ts) for name, ts in zip(names, times)}
    (d50, d99), (r50, r99) = pct["dacs"], pct["raw"]
    out = {"dacs_p50_us": round(d50, 1), "dacs_p99_us": round(d99, 1), "raw_p50_us": round(r50, 1),
           "raw_p99_us": round(r99, 1), "ratio_p50": round(d50 / r50, 3), "round_trips": n,
           "level_rejects": rejects.pop("dacs")}
    for name in names[2:]:
        p50, p99 = pct[name]
        out.update({f"{name}_p50_us": round(p50, 1), f"{name}_p99_us": round(p99, 1),
                    f"{name}_vs_plain_p50": round(p50 / d50, 3), f"{name}_level_rejects": rejects[name]})
    if secure:  # the access list's own cost: the same mutual-TLS pair with it against without
        out["acl_vs_tls_p50"] = round(pct["auth"][0] / pct["tls"][0], 3)
    return out


SUPERVISOR = r"""
import sys
from pathlib import Path
from deploy.run.deployment import load_deployment
from deploy.run.supervisor import Supervisor
dep = load_deployment(sys.argv[1]).with_overrides(seed=int(sys.argv[2]), ticks=int(sys.argv[3]))
sys.exit(Supervisor(dep, Path(sys.argv[4]), port=int(sys.argv[5]), progress=False, secure=sys.argv[6] == "1").run())
"""


def bench_lockstep(ticks: int, repeat: int = 2, seed: int = 1) -> dict:
    """The paper deployment's lockstep through the supervisor, secured (as ``dacs up``)
    and plain, the two runs at the same time (so they share the machine's load; the
    first started alternates): ticks/s (the world's own timing, start-up excluded) per
    pair, their median ratio, and whether the traces are the same."""
    import tempfile

    paper = Path(__file__).resolve().parents[1] / "paper.toml"
    ratios, rates, traces = [], {"secure": [], "plain": []}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            procs = {}
            for kind in ("secure", "plain") if i % 2 == 0 else ("plain", "secure"):
                out = Path(tmp) / f"{kind}{i}"
                procs[kind] = (subprocess.Popen([sys.executable, "-c", SUPERVISOR, str(paper), str(seed), str(ticks),
                                                 str(out), str(free_port()), "1" if kind == "secure" else "0"],
                                                stdout=subprocess.DEVNULL), out)
            got = {}
            for kind, (proc, out) in procs.items():
                if proc.wait(timeout=1800) != 0:
                    raise RuntimeError(f"the {kind} run failed; see {out / 'logs'}")
                got[kind] = json.loads((out / "world_stats.json").read_text())["ticks_per_s"]
                rates[kind].append(round(got[kind], 1))
                trace = {f.name: f.read_bytes() for f in sorted((out / "trace").iterdir())}
                traces.setdefault(kind, trace)
                if trace != traces[kind]:
                    raise RuntimeError(f"two {kind} runs of the same seed wrote different traces")
            ratios.append(got["secure"] / got["plain"])
    return {"lockstep_ticks": ticks, "lockstep_pairs": repeat, "lockstep_runs_ticks_per_s": rates,
            "lockstep_secure_vs_plain_each": [round(r, 3) for r in ratios],
            "lockstep_secure_vs_plain": round(float(np.median(ratios)), 3),
            "lockstep_identical_trace": traces["secure"] == traces["plain"]}


def _run(a) -> dict:
    out = bench_bus(n=a.n, secure=not a.no_security)
    if a.lockstep:
        out.update(bench_lockstep(a.lockstep, repeat=a.repeat))
    return out


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "bus", "bus round trip: dacs services against bare zenoh-python, and secured",
                   _run)
    sp.add_argument("--n", type=int, default=2000, help="round trips")
    sp.add_argument("--no-security", action="store_true",
                    help="only raw against dacs (skip the mutual-TLS and ACL pairs)")
    sp.add_argument("--lockstep", type=int, default=0, metavar="TICKS",
                    help="also run the paper deployment TICKS ticks secured and plain, the two at once")
    sp.add_argument("--repeat", type=int, default=2, help="with --lockstep: pairs of runs")

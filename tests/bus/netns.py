"""Hosts as Linux network namespaces on this machine, for multi-host tests.

:class:`Network` makes one namespace per host and one for a bridge (the
switch), and joins each host to the bridge with a veth pair: the host's end
is its ``eth0`` with the address the test gives, the other end is a port of
the bridge. Every host has its own loopback too, so each host's supervisor,
router and services run exactly as on a machine of their own. Nothing is
routed to the machine's own network: a host reaches only its loopback and the
other hosts' addresses. :meth:`Network.cut` takes a host's bridge port down
(the cable pulled at the switch) and :meth:`Network.mend` brings it back.

:meth:`Network.close` ends every process started in the namespaces (those this
module started, then any left, by pid) and deletes the namespaces, whatever
happened; :func:`unavailable` says why namespaces cannot be made here, if so.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

DACS = [sys.executable, "-m", "deploy.cli"]
ROOT = Path(__file__).resolve().parents[2]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r


def unavailable() -> str | None:
    """Why network namespaces cannot be made on this machine, or None if they can."""
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2) on this machine"
    if os.geteuid() != 0:
        return "not root: making network namespaces needs root (CAP_SYS_ADMIN)"
    name = f"dacsprobe{os.getpid()}"
    r = _ip("netns", "add", name, check=False)
    if r.returncode != 0:
        return f"'ip netns add' fails here: {r.stderr.strip()}"
    _ip("netns", "del", name, check=False)
    return None


class Network:
    """Hosts ``{name: address}`` on one /24 behind a bridge; use as a context manager."""

    def __init__(self, hosts: dict[str, str], prefix_len: int = 24):
        tag = f"{os.getpid() % 100000}"
        self.hosts, self.prefix_len = dict(hosts), prefix_len
        self.ns = {h: f"dacs{tag}-{h}" for h in hosts}
        self.bridge_ns = f"dacs{tag}-sw"
        self.port = {h: f"d{tag}{h}"[:15] for h in hosts}  # the bridge's port towards host h
        self.procs: list[subprocess.Popen] = []
        self._made: list[str] = []

    def __enter__(self) -> "Network":
        try:
            self.create()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def create(self) -> None:
        sw = self.bridge_ns
        _ip("netns", "add", sw)
        self._made.append(sw)
        _ip("-n", sw, "link", "add", "br0", "type", "bridge")
        _ip("-n", sw, "link", "set", "br0", "up")
        for h, addr in self.hosts.items():
            ns, port = self.ns[h], self.port[h]
            _ip("netns", "add", ns)
            self._made.append(ns)
            tmp = f"{port}x"[:15]
            _ip("link", "add", tmp, "type", "veth", "peer", "name", port)
            _ip("link", "set", tmp, "netns", ns)
            _ip("link", "set", port, "netns", sw)
            _ip("-n", sw, "link", "set", port, "master", "br0", "up")
            _ip("-n", ns, "link", "set", tmp, "name", "eth0")
            _ip("-n", ns, "addr", "add", f"{addr}/{self.prefix_len}", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")

    # --- processes ---------------------------------------------------------
    def argv(self, host: str, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host], *map(str, argv)]

    def popen(self, host: str, argv: list[str], log: Path) -> subprocess.Popen:
        """Start ``argv`` on ``host`` (in the repository, output to ``log``), its own session."""
        f = open(log, "ab")
        p = subprocess.Popen(self.argv(host, argv), stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             cwd=ROOT, start_new_session=True)
        f.close()
        self.procs.append(p)
        return p

    def run(self, host: str, argv: list[str], timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run(self.argv(host, argv), capture_output=True, text=True, timeout=timeout, cwd=ROOT)

    def dacs(self, host: str, *args, timeout: float = 60) -> subprocess.CompletedProcess:
        return self.run(host, DACS + list(args), timeout=timeout)

    def pids(self, host: str) -> list[int]:
        """The processes running in the host's namespace."""
        return [int(p) for p in _ip("netns", "pids", self.ns[host], check=False).stdout.split()]

    # --- the links ---------------------------------------------------------
    def cut(self, host: str) -> None:
        _ip("-n", self.bridge_ns, "link", "set", self.port[host], "down")

    def mend(self, host: str) -> None:
        _ip("-n", self.bridge_ns, "link", "set", self.port[host], "up")

    # --- teardown ------------------------------------------------------------
    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for ns in self._made:  # anything else still running in a namespace we made
            r = _ip("netns", "pids", ns, check=False)
            for pid in r.stdout.split():
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
        deadline = time.monotonic() + 5
        for ns in reversed(self._made):
            while _ip("netns", "pids", ns, check=False).stdout.strip() and time.monotonic() < deadline:
                time.sleep(0.05)
            _ip("netns", "del", ns, check=False)
        self._made.clear()


# --- a probe, run inside a namespace: python -m tests.bus.netns peek ... ----------------

def peek(endpoint: str, ca: str | None, cert: str | None, key: str | None, seconds: float) -> dict:
    """Join ``endpoint`` as a Zenoh client over TLS with these files (None: without) and
    count what arrives under ``dacs/**`` in ``seconds``, messages and liveliness tokens
    (those already declared included): {"joined", "samples", "tokens", "error"}."""
    import json as _json
    import threading

    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("connect/endpoints", _json.dumps([endpoint]))
    tls = "transport/link/tls/"
    if ca:
        c.insert_json5(tls + "root_ca_certificate", _json.dumps(ca))
    if cert and key:
        c.insert_json5(tls + "connect_certificate", _json.dumps(cert))
        c.insert_json5(tls + "connect_private_key", _json.dumps(key))
        c.insert_json5(tls + "enable_mtls", "true")
    try:
        s = zenoh.open(c)
    except Exception as e:  # refused: the client gives up at once
        return {"joined": False, "samples": 0, "tokens": 0, "error": str(e).splitlines()[0][:300]}
    n = {"samples": 0, "tokens": 0}
    lock = threading.Lock()

    def counter(what):
        def cb(_sample):
            with lock:
                n[what] += 1
        return cb

    subs = [s.declare_subscriber("dacs/**", counter("samples")),
            s.liveliness().declare_subscriber("dacs/**", counter("tokens"), history=True)]
    time.sleep(seconds)  # a fixed listening window: the count over it is the result
    joined = bool(list(s.info.routers_zid()))
    for sub in subs:
        sub.undeclare()
    s.close()
    return {"joined": joined, **n, "error": None}


class Host:
    """``dacs up FILE --host NAME`` in the host's namespace (``certs``: the folder of ``dacs
    certs``), with ``--out out --ticks ticks`` and the ``extra`` options."""

    def __init__(self, net: Network, name: str, certs: Path, out: Path, file: Path, *extra, ticks: int):
        from deploy.run.netutil import free_port

        self.net, self.name, self.out = net, name, out
        self.port = free_port()
        self.log = out.parent / f"{out.name}.supervisor.log"
        self.proc = net.popen(name, DACS + ["up", file, "--host", name, "--certs", certs, "--out", out,
                                            "--port", self.port, "--ticks", ticks, "--quiet", *extra], self.log)

    def follow_clock(self, robot: str = "r0") -> "Host":
        """Follow the world's clock from a client on this host's loopback (its sense of ``robot``)."""
        self.clock = self.out.parent / f"{self.out.name}.ticks"
        self.net.popen(self.name, [sys.executable, "-m", "tests.bus.netns", "ticks", f"tls/127.0.0.1:{self.port}",
                                   f"dacs/{robot}/world/sense", self.out / "security" / "tool.json"], self.clock)
        return self

    def world_tick(self) -> int | None:
        """The world's latest tick (its sense of the followed robot), None before the first."""
        lines = self.clock.read_text().split() if self.clock.exists() else []
        return int(lines[-1]) if lines else None

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def output(self) -> str:
        return self.log.read_text()[-3000:]


def dacs_certs(file: Path, folder: Path) -> Path:
    """``dacs certs FILE --out folder``: every host's credentials folder, no CA key kept."""
    r = subprocess.run(DACS + ["certs", str(file), "--out", str(folder)], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    if r.returncode != 0:
        raise RuntimeError(f"dacs certs {file}: {r.stderr[-2000:]}")
    return folder


def cut_until_paused(net: Network, host: str, clock: Host, max_s: float) -> list:
    """Cut ``host`` off until the world's clock (as ``clock`` follows it) has stood still
    for a while, at least 2.5 s in all and at most ``max_s``; mend it; the ticks seen."""
    from .conftest import wait_for

    t_cut = time.monotonic()
    net.cut(host)
    try:
        held = [clock.world_tick()]
        wait_for(lambda: held.append(clock.world_tick()) or (time.monotonic() - t_cut >= 2.5 and held[-1] == held[-2]),
                 timeout=max_s, every=0.2, what=f"the world paused while {host} is cut off")
    finally:
        net.mend(host)
    return held


def assert_same_traces(outs: dict[str, Path], on: dict[str, tuple], ref: Path, ticks: int) -> None:
    """Every level's trace on each host (``on``: host -> its levels) has every tick once and
    equals the one-host run's in ``ref``."""
    for host, names in on.items():
        for name in names:
            got = outs[host] / "trace" / f"{name}.csv"
            assert ticks_of(got) == list(range(ticks)), f"{name}: a tick lost or doubled"
            assert trace(got) == trace(ref / "trace" / f"{name}.csv"), f"trace {name} differs from one host's"


def trace(path: Path) -> bytes:
    return path.read_bytes()


def ticks_of(path: Path) -> list[int]:
    import csv

    with open(path) as f:
        return [int(row["tick"]) for row in csv.DictReader(f)]


def follow_ticks(endpoint: str, key: str, credential: str) -> None:
    """Print the tick of every new message on ``key`` (the world's sense of a robot: the
    clock), one line each, as a client of the router at ``endpoint`` with the run's tool
    credential file (waited for, and the router, until both are there)."""
    import msgpack
    import zenoh

    from deploy.security import client_bus

    while True:
        try:
            s = zenoh.open(client_bus(endpoint, credential).to_zenoh())
            break
        except Exception:  # the run's credentials not written yet, or the router not up
            time.sleep(0.2)
    last = [-1]

    def cb(sample):
        t = msgpack.unpackb(sample.payload.to_bytes(), raw=False).get("tick", -1)
        if t > last[0]:
            last[0] = t
            print(t, flush=True)

    s.declare_subscriber(key, cb)
    while True:
        time.sleep(1)


if __name__ == "__main__":
    import json as _json

    if sys.argv[1:2] == ["ticks"] and len(sys.argv) == 5:
        follow_ticks(*sys.argv[2:])
    if sys.argv[1:2] != ["peek"] or len(sys.argv) != 7:
        raise SystemExit("usage: python -m tests.bus.netns peek ENDPOINT CA|- CERT|- KEY|- SECONDS\n"
                         "       python -m tests.bus.netns ticks ENDPOINT KEY CREDENTIAL")
    ep, ca_, cert_, key_, secs = sys.argv[2:]
    none = lambda v: None if v == "-" else v  # noqa: E731
    print(_json.dumps(peek(ep, none(ca_), none(cert_), none(key_), float(secs))))

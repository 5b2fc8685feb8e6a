"""The supervisor, `dacs ps`, restarts, malformed payloads and clean stops,
with real processes on a real Zenoh bus."""
from __future__ import annotations

import signal
import time

import msgpack
import pytest

from dacs_bus import keys
from deploy.security import open_client

from .conftest import HERE, dacs, pid_alive, wait_for

pytestmark = pytest.mark.bus
LOCKSTEP = HERE / "deployments" / "lockstep.toml"
SERVICES = {"world", "r0.ctl", "r0.top"}


def health(endpoint: str, name: str) -> dict:
    with open_client(endpoint) as s:
        for rep in s.get(keys.health(name), timeout=3.0):
            if rep.ok:
                return msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
    raise AssertionError(f"no health reply from {name}")


def test_lifecycle_restart_rejects_and_clean_stop(up_factory):
    up = up_factory(LOCKSTEP, "--ticks", "10000000", "--drive")  # a credential that may put anywhere
    wait_for(lambda: "ready" in up.output(), 60, what="supervisor ready")
    svcs = wait_for(lambda: (lambda b: b if SERVICES <= set(b) else None)(up.by_name()), 20, what="ps lists all")
    for name in SERVICES:
        assert svcs[name]["pid"] and svcs[name]["state"] == "running", svcs[name]
    assert svcs["r0.ctl"]["robot"] == "r0"

    # SIGKILL a level: the supervisor restarts it and it is alive again, with a new pid
    old_pid = svcs["r0.ctl"]["pid"]
    import os
    os.kill(old_pid, signal.SIGKILL)
    new = wait_for(lambda: (lambda s: s if s and s["pid"] != old_pid else None)(up.by_name().get("r0.ctl")),
                   30, what="r0.ctl restarted")
    assert new["state"] == "running" and pid_alive(new["pid"]) and not pid_alive(old_pid)
    t0 = up.by_name()["world"]["ticks"]
    wait_for(lambda: up.by_name()["world"]["ticks"] > t0 + 20, 20, what="the world ticks on after the restart")

    # malformed payloads on every key each service listens to
    listened = {
        "world": [keys.act("r0"), keys.fault("r0"), keys.reset("r0")],
        "r0.ctl": [keys.sense("r0"), keys.cmd("r0", "ctl")],
        "r0.top": [keys.report("r0", "ctl")],
    }
    before = {n: health(up.endpoint, n)["rejects"] for n in listened}
    bad = [b"\x00garbage", msgpack.packb({"v": 1, "t": "act", "tick": 0}), msgpack.packb([1, 2, 3]),
           msgpack.packb({"v": 7, "t": "cmd"})]

    def all_rejected() -> bool:
        hs = {name: health(up.endpoint, name) for name in listened}
        return all(hs[name]["rejects"].get(k, 0) >= before[name].get(k, 0) + len(bad)
                   for name, ks in listened.items() for k in ks)

    with open_client(up.endpoint, role="drive") as s:
        def send_and_check() -> bool:  # again until every service counted them (routes take a moment)
            for ks in listened.values():
                for k in ks:
                    for b in bad:
                        s.put(k, b)
            return wait_for(all_rejected, 1.0, every=0.1, what="rejects", fail=False)
        wait_for(send_and_check, 20, every=0.0, what="every malformed payload rejected by its service")
    for name in listened:
        assert health(up.endpoint, name)["state"] == "running"
    # still stepping after the garbage
    t1 = up.by_name()["world"]["ticks"]
    wait_for(lambda: up.by_name()["world"]["ticks"] > t1 + 20, 20, what="ticks after garbage")

    # Ctrl-C: everything stops within 5 s, no process left behind
    pids = [s["pid"] for s in up.ps()]
    t = time.monotonic()
    code = up.stop(signal.SIGINT, timeout=10)
    assert time.monotonic() - t < 5.0
    assert code == 130
    assert not [p for p in pids if pid_alive(p)]


def test_job_end_stops_all_with_job_status(up_factory, tmp_path):
    up = up_factory(LOCKSTEP, "--ticks", "120", name="short")
    code = up.proc.wait(timeout=90)
    assert code == 0, up.output()
    trace = (up.out / "trace" / "r0.ctl.csv").read_text().splitlines()
    assert trace[0].startswith("tick,phase,") and len(trace) == 121
    assert [int(r.split(",")[0]) for r in trace[1:]] == list(range(120))
    assert (up.out / "checkpoints" / "r0.ctl.ckpt").exists()
    assert "finished 120 ticks" in (up.out / "logs" / "world.log").read_text()


def test_bad_deployment_file_stops_with_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(LOCKSTEP.read_text().replace('plugin = "scripted"', 'plugin = 5'))
    r = dacs("up", bad, "--out", tmp_path / "o")
    assert r.returncode == 2
    assert str(bad) in r.stderr and "robots[0].levels[0].plugin" in r.stderr and "expected a string" in r.stderr

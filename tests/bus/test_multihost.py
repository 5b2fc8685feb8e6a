"""The collective on two hosts, each a Linux network namespace with its own loopback,
joined through a bridge (tests/bus/netns.py): deploy/two_hosts.toml, the world and r0 on
host a, r1 on host b, the routers linked by mutual TLS on the file's addresses.

Default run: the traces across the two hosts, through a cut of host b's link shorter
than the routers' lease, are byte-identical to one host's (``dacs run`` of
deploy/collective.toml, which test_collective shows equal to its ``dacs up``), and the
world is seen to pause while the link is down. Meanwhile, on a third machine (c) outside
the deployment, a client with another CA's certificate, or none, gets nothing from host
a's TLS endpoint, and one with host a's tool credential (the control) sees the run.
A cut past ``[hosts] lost_after_s`` stops both hosts with EXIT_HOST_LOST. Slow: a cut
longer than the lease, and the loss and restart of host b's supervisor.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deploy.run.hosts import HOST_LEASE_MS

from .conftest import wait_for
from .netns import DACS, Host, Network, assert_same_traces, cut_until_paused, dacs_certs, ticks_of, trace, unavailable

REASON = unavailable()
pytestmark = [pytest.mark.bus, pytest.mark.skipif(REASON is not None, reason=f"network namespaces: {REASON}")]

ROOT = Path(__file__).resolve().parents[2]
TWO_HOSTS = ROOT / "deploy" / "two_hosts.toml"
COLLECTIVE = ROOT / "deploy" / "collective.toml"
ADDRESSES = {"a": "10.77.0.1", "b": "10.77.0.2"}  # those of deploy/two_hosts.toml
OUTSIDER = {"c": "10.77.0.3"}  # a machine on the same network, not in the deployment
ON = {"a": ("r0.gait", "r0.locomotion"), "b": ("r1.gait", "r1.locomotion")}
TICKS = 600


@pytest.fixture(scope="module")
def net():
    with Network({**ADDRESSES, **OUTSIDER}) as n:
        yield n


@pytest.fixture(scope="module")
def certs(net, tmp_path_factory):
    """The folder `dacs certs deploy/two_hosts.toml` writes: a/ and b/, no CA key."""
    folder = dacs_certs(TWO_HOSTS, tmp_path_factory.mktemp("certs") / "two_hosts")
    assert (folder / "a" / "bundle.json").is_file() and not list(folder.rglob("ca.key"))
    return folder


def baseline(tmp_path: Path, ticks: int = TICKS):
    """``dacs run`` of the one-host collective, started in the background."""
    out = tmp_path / "one_host"

    p = subprocess.Popen(DACS + ["run", str(COLLECTIVE), "--ticks", str(ticks), "--out", str(out), "--quiet"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return p, out


def peek(net: Network, host: str, *files, seconds: float = 1.5):
    """Start a client on ``host`` that joins host a's TLS endpoint with these files (CA,
    certificate, key; None: without) and counts what it receives; ``.result()`` waits."""

    p = subprocess.Popen(net.argv(host, [sys.executable, "-m", "tests.bus.netns", "peek",
                                         f"tls/{ADDRESSES['a']}:7447", *[f or "-" for f in files], seconds]),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    net.procs.append(p)

    def result() -> dict:
        out, err = p.communicate(timeout=60)
        assert p.returncode == 0, err[-2000:]
        return json.loads(out.strip().splitlines()[-1])

    p.result = result
    return p


def test_two_hosts_through_a_short_cut_equal_one_host(net, certs, tmp_path):
    base, base_out = baseline(tmp_path)
    b = Host(net, "b", certs, tmp_path / "b", TWO_HOSTS, ticks=TICKS)
    a = Host(net, "a", certs, tmp_path / "a", TWO_HOSTS, ticks=TICKS).follow_clock()
    from deploy.security import TOOL, Grant, make_credentials

    foreign = make_credentials(tmp_path / "foreign", [Grant(TOOL)]).folder  # another run's tool credential
    own = tmp_path / "a" / "security"
    wait_for(lambda: (a.world_tick() or 0) >= TICKS // 4, timeout=120, every=0.2, what="a quarter of the run")

    # cut host b off for a few seconds (less than the routers' lease): the clock stops, then goes on.
    # Meanwhile, from machine c (not in the deployment): a client of host a's TLS endpoint with
    # another CA's certificate, or none, gets nothing, no message and no token; with host a's
    # tool credential (the control) it sees the services' tokens
    b_level = certs / "b" / "services"  # a member of host b's folder, at host a
    probes = [peek(net, "c", foreign / "ca.pem", foreign / "tool.pem", foreign / "tool.key"),  # another CA's
              peek(net, "c", certs / "a" / "ca.pem", None, None),  # no client certificate
              peek(net, "c", certs / "b" / "ca.pem", b_level / "r1.locomotion.pem", b_level / "r1.locomotion.key"),
              peek(net, "c", own / "ca.pem", own / "tool.pem", own / "tool.key")]  # the control
    t_cut = time.monotonic()
    held = cut_until_paused(net, "b", a, HOST_LEASE_MS / 1000 - 4)
    cut_s = time.monotonic() - t_cut
    wrong_ca, no_cert, other_host, control = [p.result() for p in probes]  # they listened during the cut
    assert cut_s < HOST_LEASE_MS / 1000 - 2
    assert held[-1] is not None and held[-1] < TICKS - 100, held  # it paused mid-run, not at the end
    assert (wrong_ca["samples"], wrong_ca["tokens"], wrong_ca["joined"]) == (0, 0, False), wrong_ca
    assert (no_cert["samples"], no_cert["tokens"], no_cert["joined"]) == (0, 0, False), no_cert
    # the deployment's CA signed it, so it links; but it is no subject of a's ACL: it gets nothing
    assert other_host["joined"] and (other_host["samples"], other_host["tokens"]) == (0, 0), other_host
    assert control["joined"] and control["tokens"] >= 5, control  # the world and four levels, both hosts

    assert a.wait(timeout=120) == 0, a.output()
    assert b.wait(timeout=30) == 0, b.output()  # b ends with the world's done
    stats = json.loads((tmp_path / "a" / "world_stats.json").read_text())
    assert stats["ticks"] == TICKS and stats["finished"] and stats["rejects"] == 0
    assert base.wait(timeout=240) == 0, base.stderr.read()[-2000:]
    assert_same_traces({h: tmp_path / h for h in ON}, ON, base_out, TICKS)
    assert not (tmp_path / "b" / "trace" / "r0.gait.csv").exists()  # each host ran only its own services


@pytest.mark.slow
def test_a_cut_longer_than_the_lease_holds_the_far_robot_still(net, certs, tmp_path):
    """Past the lease the routers drop the link and b's tokens: r1's controller counts as
    dead, r1 holds still while r0 goes on, and when the link is back r1's levels go on from
    the world's tick (the ticks in between are not in r1's trace; none is doubled)."""
    ticks = 1200
    base, base_out = baseline(tmp_path, ticks)
    b = Host(net, "b", certs, tmp_path / "b", TWO_HOSTS, ticks=ticks)
    a = Host(net, "a", certs, tmp_path / "a", TWO_HOSTS, ticks=ticks).follow_clock()
    wait_for(lambda: (a.world_tick() or 0) >= ticks // 5, timeout=120, every=0.3, what="a fifth of the run")
    net.cut("b")
    try:
        t0 = a.world_tick()
        # past the lease the world goes on without r1
        wait_for(lambda: (a.world_tick() or 0) > t0 + 50, timeout=HOST_LEASE_MS / 1000 + 20, every=0.5,
                 what="the world going on without host b")
    finally:
        net.mend("b")
    assert a.wait(timeout=300) == 0, a.output()
    assert b.wait(timeout=60) == 0, b.output()
    assert base.wait(timeout=300) == 0
    for name in ON["a"]:  # r0 never waited for r1: its run is the uninterrupted one
        assert trace(tmp_path / "a" / "trace" / f"{name}.csv") == trace(base_out / "trace" / f"{name}.csv")
    for name in ON["b"]:
        t = ticks_of(tmp_path / "b" / "trace" / f"{name}.csv")
        assert t == sorted(set(t)) and t[-1] == ticks - 1, f"{name}: a tick doubled or the end missing"
        assert len(t) < ticks - 50, f"{name}: no ticks missed across a cut longer than the lease"


@pytest.mark.slow
def test_host_b_lost_then_restarted_from_its_checkpoints(net, certs, tmp_path):
    """Kill host b's supervisor: its levels stop (writing their checkpoints), r1 holds still,
    r0 goes on. Start it again with --init: r1's levels start from those checkpoints at the
    world's tick, and the run ends on both hosts."""
    ticks = 1500
    base, base_out = baseline(tmp_path, ticks)
    b = Host(net, "b", certs, tmp_path / "b", TWO_HOSTS, ticks=ticks)
    a = Host(net, "a", certs, tmp_path / "a", TWO_HOSTS, ticks=ticks).follow_clock()
    wait_for(lambda: (a.world_tick() or 0) >= 600, timeout=150, every=0.3, what="tick 600")
    os.kill(b.proc.pid, signal.SIGKILL)  # the supervisor only; its services follow (PR_SET_PDEATHSIG)
    b.proc.wait()
    ckpt = tmp_path / "b" / "checkpoints" / "r1.locomotion.ckpt"
    wait_for(lambda: not net.pids("b"), timeout=20, what="host b's services gone")
    lost_at = a.world_tick()
    wait_for(lambda: (a.world_tick() or 0) > lost_at + 100, timeout=60, what="r0 going on while r1 holds still")
    assert ckpt.is_file()
    b2 = Host(net, "b", certs, tmp_path / "b2", TWO_HOSTS, "--init", tmp_path / "b", ticks=ticks)
    assert a.wait(timeout=300) == 0, a.output()
    assert b2.wait(timeout=60) == 0, b2.output()
    assert base.wait(timeout=300) == 0
    for name in ON["a"]:
        assert trace(tmp_path / "a" / "trace" / f"{name}.csv") == trace(base_out / "trace" / f"{name}.csv")
    first = ticks_of(tmp_path / "b" / "trace" / "r1.locomotion.csv")
    second = ticks_of(tmp_path / "b2" / "trace" / "r1.locomotion.csv")
    assert first == list(range(len(first))) and second[-1] == ticks - 1
    assert second[0] > lost_at + 100 and second == sorted(set(second))
    log = (tmp_path / "b2" / "logs" / "r1.locomotion.log").read_text()
    assert "starts from the learned state in" in log and str(tmp_path / "b" / "checkpoints") in log


def test_a_host_lost_past_the_deadline_stops_both_sides_cleanly(net, certs, tmp_path):
    """Cut host b for longer than the lease and ``[hosts] lost_after_s``: each side sees the
    other's tokens gone past the deadline, stops its services (their checkpoints written),
    says which host was lost and exits with EXIT_HOST_LOST; neither hangs."""
    from deploy.run.hosts import EXIT_HOST_LOST

    file = tmp_path / "two_hosts.toml"
    file.write_text(TWO_HOSTS.read_text().replace("[hosts.a]", "[hosts]\nlost_after_s = 2\n\n[hosts.a]", 1)
                    .replace('file = "world/', f'file = "{ROOT}/world/'))
    ticks = 100_000  # the run would outlast the test: only the loss ends it
    b = Host(net, "b", certs, tmp_path / "b", file, ticks=ticks)
    a = Host(net, "a", certs, tmp_path / "a", file, ticks=ticks).follow_clock()
    wait_for(lambda: (a.world_tick() or 0) >= 300, timeout=120, every=0.3, what="tick 300")
    net.cut("b")
    try:
        codes = {h.name: h.wait(timeout=HOST_LEASE_MS / 1000 + 30) for h in (a, b)}
    finally:
        net.mend("b")
    assert codes == {"a": EXIT_HOST_LOST, "b": EXIT_HOST_LOST}, (codes, a.output(), b.output())
    for h, other in ((a, "b"), (b, "a")):
        assert f"dacs: host {other} lost: its services' tokens gone since" in h.output(), h.output()
        assert "lost_after_s = 2" in h.output() and f"--init {h.out}" in h.output()
    for name in ON["a"]:
        assert (tmp_path / "a" / "checkpoints" / f"{name}.ckpt").is_file()
    for name in ON["b"]:
        assert (tmp_path / "b" / "checkpoints" / f"{name}.ckpt").is_file()

"""Four sharing robots on three hosts (deploy/three_hosts.toml: the world on a, r0 and r1 on
b, r2 and r3 on c), each host a network namespace (tests/bus/netns.py). Their locomotion
ABMs exchange what they learned across the hosts' routers every 50 ticks. Default run: the
traces, through a cut of host c shorter than the routers' lease, are byte-identical to
``dacs run deploy/collective_shared.toml`` (which tests/bus/test_sharing.py shows equal to its
``dacs up``), and the world pauses while c is cut off. A cut past ``[hosts] lost_after_s``
stops every host with EXIT_HOST_LOST."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from deploy.run.hosts import EXIT_HOST_LOST, HOST_LEASE_MS

from .conftest import wait_for
from .netns import DACS, Host, Network, assert_same_traces, cut_until_paused, dacs_certs, unavailable

REASON = unavailable()
pytestmark = [pytest.mark.bus, pytest.mark.skipif(REASON is not None, reason=f"network namespaces: {REASON}")]

ROOT = Path(__file__).resolve().parents[2]
THREE_HOSTS = ROOT / "deploy" / "three_hosts.toml"
SHARED = ROOT / "deploy" / "collective_shared.toml"
ADDRESSES = {"a": "10.77.0.1", "b": "10.77.0.2", "c": "10.77.0.3"}  # those of deploy/three_hosts.toml
ON = {"b": ("r0.locomotion", "r0.gait", "r1.locomotion", "r1.gait"),
      "c": ("r2.locomotion", "r2.gait", "r3.locomotion", "r3.gait")}
TICKS = 400


@pytest.fixture(scope="module")
def net():
    with Network(ADDRESSES) as n:
        yield n


@pytest.fixture(scope="module")
def certs(net, tmp_path_factory):
    return dacs_certs(THREE_HOSTS, tmp_path_factory.mktemp("certs") / "three_hosts")


def start(net, certs, tmp_path: Path, file: Path, ticks: int) -> dict[str, Host]:
    hosts = {h: Host(net, h, certs, tmp_path / h, file, ticks=ticks) for h in ("c", "b", "a")}
    hosts["a"].follow_clock("r2")  # the clock as c's robots see it
    return hosts


def test_three_hosts_sharing_through_a_short_cut_equal_one_host(net, certs, tmp_path):
    ref = tmp_path / "one_host"
    base = subprocess.Popen(DACS + ["run", str(SHARED), "--ticks", str(TICKS), "--out", str(ref), "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    hosts = start(net, certs, tmp_path, THREE_HOSTS, TICKS)
    a = hosts["a"]
    wait_for(lambda: (a.world_tick() or 0) >= TICKS // 4, timeout=180, every=0.2, what="a quarter of the run")
    held = cut_until_paused(net, "c", a, HOST_LEASE_MS / 1000 - 4)  # shorter than the lease
    assert held[-1] is not None and held[-1] < TICKS - 50, held
    assert a.wait(timeout=240) == 0, a.output()
    for h in ("b", "c"):
        assert hosts[h].wait(timeout=60) == 0, hosts[h].output()  # they end with the world's done
    assert base.wait(timeout=300) == 0, base.stderr.read()[-2000:]
    assert_same_traces({h: tmp_path / h for h in ON}, ON, ref, TICKS)
    shares = (tmp_path / "c" / "logs" / "r2.locomotion.log").read_text()
    assert "merging without" not in shares, shares[-2000:]  # every exchange had every peer's share


@pytest.mark.slow
def test_host_c_lost_past_the_deadline_stops_every_host(net, certs, tmp_path):
    """c is cut off past the lease and the deadline: a (the world's host) loses c and stops,
    c loses a, and b, which depends on a, loses it once a's services are gone: all three exit
    with EXIT_HOST_LOST and keep their levels' checkpoints."""
    file = tmp_path / "three_hosts.toml"
    file.write_text(THREE_HOSTS.read_text().replace("[hosts]\n", "[hosts]\nlost_after_s = 2\n", 1)
                    .replace('file = "world/', f'file = "{ROOT}/world/'))
    hosts = start(net, certs, tmp_path, file, 100_000)
    wait_for(lambda: (hosts["a"].world_tick() or 0) >= 200, timeout=180, every=0.3, what="tick 200")
    net.cut("c")
    try:
        codes = {h: p.wait(timeout=HOST_LEASE_MS / 1000 + 40) for h, p in hosts.items()}
    finally:
        net.mend("c")
    assert codes == {"a": EXIT_HOST_LOST, "b": EXIT_HOST_LOST, "c": EXIT_HOST_LOST}, \
        (codes, {h: p.output() for h, p in hosts.items()})
    assert "dacs: host c lost" in hosts["a"].output() and "dacs: host a lost" in hosts["c"].output()
    assert "dacs: host a lost" in hosts["b"].output()
    for h, names in ON.items():
        for name in names:
            if name.endswith("locomotion"):
                assert (tmp_path / h / "checkpoints" / f"{name}.ckpt").is_file(), name

"""Multi-host deployments: the [hosts] table, host fields, placement and the routers'
configuration (deploy/hosts.py), and the certificates (deploy/certs.py)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from deploy.certs import CertError, check_host_files, make_certs
from deploy.deployment import DeploymentError, load_deployment
from deploy.hosts import (HOST_LEASE_MS, certificate_names, check_host, endpoint_address, host_router_config,
                          local_plans, service_hosts)
from deploy.supervisor import plan_services

ROOT = Path(__file__).resolve().parents[2]
TWO_HOSTS = ROOT / "deploy" / "two_hosts.toml"
BODY = """
[run]
name = "t"
[[phases]]
name = "p"
ticks = 10
[[robots]]
name = "r0"
{r0}
[[robots.levels]]
name = "locomotion"
plugin = "scripted"
{lv}
[[robots.levels]]
name = "drive"
plugin = "commander"
[[robots]]
name = "r1"
levels_from = "r0"
{r1}
"""


def write(tmp_path, hosts: str, world: str = 'host = "a"', r0: str = 'host = "a"', r1: str = 'host = "b"',
          lv: str = "") -> Path:
    p = tmp_path / "d.toml"
    p.write_text(hosts + f"\n[world]\n{world}\n" + BODY.format(r0=r0, r1=r1, lv=lv))
    return p


HOSTS = '[hosts.a]\nlisten = ["tls/10.0.0.1:7447"]\n[hosts.b]\nlisten = ["tls/10.0.0.2:7447"]\n'


def fails(tmp_path, match: str, **kw):
    with pytest.raises(DeploymentError, match=match) as e:
        load_deployment(write(tmp_path, kw.pop("hosts", HOSTS), **kw))
    assert str(tmp_path / "d.toml") in str(e.value)
    return str(e.value)


def test_the_shipped_two_host_file_places_one_robot_per_host():
    dep = load_deployment(TWO_HOSTS)
    assert service_hosts(dep) == {"world": "a", "r0.locomotion": "a", "r0.gait": "a",
                                  "r1.locomotion": "b", "r1.gait": "b"}
    assert dep.hosts["a"].connect == [] and dep.hosts["b"].connect == dep.hosts["a"].listen
    assert certificate_names(dep) == {"a": ["10.77.0.1"], "b": ["10.77.0.2"]}
    # the same robots, levels and parameters as the collective: the same seeds, the same traces
    one = load_deployment(ROOT / "deploy" / "collective.toml")
    assert [(r.name, [(lv.name, lv.params, dep.level_seed(r.name, lv)) for lv in r.levels]) for r in dep.robots] == \
        [(r.name, [(lv.name, lv.params, one.level_seed(r.name, lv)) for lv in r.levels]) for r in one.robots]
    assert dep.phases == one.phases and dep.seed == one.seed and dep.world_file == one.world_file


def test_placement_level_host_wins_and_levels_from_takes_the_new_robots_host(tmp_path):
    dep = load_deployment(write(tmp_path, HOSTS, lv='host = "b"'))
    assert service_hosts(dep) == {"world": "a", "r0.locomotion": "b", "r0.drive": "a",
                                  "r1.locomotion": "b", "r1.drive": "b"}
    plans = plan_services(dep, tmp_path / "out", 7447)
    assert [p.name for p in local_plans(dep, plans, "a")] == ["r0.drive", "world"]
    assert [p.name for p in local_plans(dep, plans, "b")] == ["r0.locomotion", "r1.locomotion", "r1.drive"]
    world = plans[-1].spec["world"]  # the world waits for every level, on every host
    assert len(world["await_alive"]) == 4


def test_host_errors_name_the_file_and_field(tmp_path):
    assert "field 'robots[1].host'" in fails(tmp_path, "one of the hosts", r1='host = "c"')
    assert "field 'world.host'" in fails(tmp_path, "the host the world runs on", world="")
    assert "field 'robots[1].host'" in fails(tmp_path, "robot's levels", r1="")
    assert "field 'hosts.b.listen'" in fails(tmp_path, "at least one endpoint",
                                             hosts='[hosts.a]\nlisten = ["tls/10.0.0.1:7447"]\n[hosts.b]\n'
                                                   'connect = []\n')
    assert "hosts.a.listen[0]" in fails(tmp_path, "links between hosts are TLS",
                                        hosts=HOSTS.replace("tls/10.0.0.1", "tcp/10.0.0.1"))
    fails(tmp_path, "no address another host can reach", hosts=HOSTS.replace("10.0.0.1", "0.0.0.0"))
    assert "hosts.b.connect[0]" in fails(tmp_path, "the listen endpoint of another host",
                                         hosts=HOSTS + 'connect = ["tls/10.0.0.9:7447"]\n')
    fails(tmp_path, "links that join host 'b'", hosts=HOSTS + "connect = []\n")
    fails(tmp_path, "at least two hosts", hosts='[hosts.a]\nlisten = ["tls/10.0.0.1:7447"]\n', r1='host = "a"')
    fails(tmp_path, "unknown field", hosts=HOSTS + 'address = "x"\n')
    # host fields without [hosts]
    assert "field 'world.host'" in fails(tmp_path, "without a .hosts. table", hosts="")
    assert "field 'robots[0].host'" in fails(tmp_path, "without a .hosts. table", hosts="", world="")


def test_endpoint_address():
    assert endpoint_address("tls/10.0.0.1:7447") == ("10.0.0.1", 7447)
    assert endpoint_address("tls/[fd00::1]:7447") == ("fd00::1", 7447)
    assert endpoint_address("tls/hosta.lan:7000") == ("hosta.lan", 7000)
    for bad in ("tcp/10.0.0.1:7447", "tls/10.0.0.1", "tls/10.0.0.1:0", "tls/:7447", "tls/[::]:7447"):
        with pytest.raises(ValueError):
            endpoint_address(bad)


def test_check_host_for_dacs_up():
    dep = load_deployment(TWO_HOSTS)
    check_host(dep, "b")
    with pytest.raises(ValueError, match="expected --host NAME"):
        check_host(dep, None)
    with pytest.raises(ValueError, match="expected one of the hosts"):
        check_host(dep, "c")
    with pytest.raises(ValueError, match="has no .hosts. table"):
        check_host(load_deployment(ROOT / "deploy" / "collective.toml"), "a")


def test_certificates_name_the_hosts_addresses_and_chain_to_one_ca(tmp_path):
    from cryptography import x509

    dep = load_deployment(TWO_HOSTS)
    files = make_certs(tmp_path / "c", certificate_names(dep))
    assert sorted(p.name for p in files) == ["a.key", "a.pem", "b.key", "b.pem", "ca.key", "ca.pem"]
    assert all((p.stat().st_mode & 0o077) == 0 for p in files if p.suffix == ".key")
    ca = x509.load_pem_x509_certificate((tmp_path / "c" / "ca.pem").read_bytes())
    b = x509.load_pem_x509_certificate((tmp_path / "c" / "b.pem").read_bytes())
    b.verify_directly_issued_by(ca)
    sans = b.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in sans.get_values_for_type(x509.IPAddress)] == ["10.77.0.2"]
    # a host added later is signed by the same CA
    make_certs(tmp_path / "c", {"c": ["hostc.lan"]})
    x509.load_pem_x509_certificate((tmp_path / "c" / "c.pem").read_bytes()).verify_directly_issued_by(ca)
    assert check_host_files(tmp_path / "c", "a").cert == tmp_path / "c" / "a.pem"
    with pytest.raises(CertError, match="d.pem: no such file"):
        check_host_files(tmp_path / "c", "d")


def test_router_config_listens_on_loopback_and_tls_with_mutual_tls(tmp_path):
    dep = load_deployment(TWO_HOSTS)
    make_certs(tmp_path / "c", certificate_names(dep))
    cfg = host_router_config(dep, "b", 7450, tmp_path / "c")
    assert json.loads(cfg.get_json("mode")) == "router"
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7450", "tls/10.77.0.2:7447"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tls/10.77.0.1:7447"]
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == HOST_LEASE_MS
    tls = json.loads(cfg.get_json("transport/link/tls"))
    assert tls["enable_mtls"] is True and tls["listen_certificate"].endswith("/b.pem")
    assert tls["root_ca_certificate"].endswith("/ca.pem") and tls["connect_private_key"].endswith("/b.key")

"""Multi-host deployments: the [hosts] table, host fields, placement and the routers'
configuration (deploy/run/hosts.py), and the deployment's CA (deploy/security/certs.py)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from dacs_bus.config import router_config
from deploy.run.deployment import DeploymentError, load_deployment
from deploy.run.hosts import (HOST_LEASE_MS, LOST_AFTER_S, LostHostWatch, check_host, endpoint_address,
                          host_addresses, host_router_config, local_plans, service_hosts, watched_hosts)
from deploy.run.supervisor import plan_services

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
    assert host_addresses(dep, "a") == ["10.77.0.1"] and host_addresses(dep, "b") == ["10.77.0.2"]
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
    assert "field 'hosts.lost_after_s'" in fails(tmp_path, "a number of seconds > 0",
                                                 hosts="[hosts]\nlost_after_s = 0\n" + HOSTS)
    fails(tmp_path, "a number of seconds", hosts='[hosts]\nlost_after_s = "30"\n' + HOSTS)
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


def test_dacs_certs_signs_each_hosts_bundle_once_and_keeps_no_ca_key(tmp_path):
    """``dacs certs``: one folder per host, its members' credentials chained to one CA whose
    key is not kept; the router's certificate names the host's address, which the other
    router checks on connect; a bundle on the wrong host, or for other members, is refused."""
    import shutil

    from cryptography import x509

    from deploy.run.hosts import check_bundle, host_members, make_bundles
    from deploy.security import load_run_credentials, router_bus

    dep = load_deployment(TWO_HOSTS)
    plans = plan_services(dep, tmp_path / "out", 7447)
    bundles = make_bundles(dep, plans, tmp_path / "c")
    assert sorted(bundles) == ["a", "b"] and not list((tmp_path / "c").rglob("ca.key"))
    root = x509.load_pem_x509_certificate((bundles["a"] / "ca.pem").read_bytes())
    assert (bundles["b"] / "ca.pem").read_bytes() == (bundles["a"] / "ca.pem").read_bytes()
    for host in ("a", "b"):
        assert check_bundle(dep, host, tmp_path / "c", host_members(dep, plans, host)) == bundles[host]
        creds = load_run_credentials(bundles[host])
        router = x509.load_pem_x509_certificate(creds.router.cert.read_bytes())
        router.verify_directly_issued_by(root)
        sans = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert {"a": "10.77.0.1", "b": "10.77.0.2"}[host] in [str(ip) for ip in sans.get_values_for_type(x509.IPAddress)]
        assert sorted(creds.services) == sorted(n for n, h in service_hosts(dep).items() if h == host)
        cfg = host_router_config(dep, host, router_bus(router_config(7450), creds))
        assert json.loads(cfg.get_json("mode")) == "router"
        listen = json.loads(cfg.get_json("listen/endpoints"))
        assert listen == ["tls/127.0.0.1:7450"] + dep.hosts[host].listen
        assert json.loads(cfg.get_json("connect/endpoints")) == dep.hosts[host].connect
        assert json.loads(cfg.get_json("transport/link/tx/lease")) == HOST_LEASE_MS
        tls = json.loads(cfg.get_json("transport/link/tls"))
        assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
        assert tls["listen_certificate"] == str(creds.router.cert)
        assert json.loads(cfg.get_json("access_control"))["default_permission"] == "deny"
    # a member of b's bundle is no subject of a's access list: on host a it can do nothing
    acl_a = json.loads((bundles["a"] / "acl.json").read_text())
    assert "service:r1.locomotion" not in {cn for sub in acl_a["subjects"] for cn in sub["cert_common_names"]}
    # host a's folder given to host b; members that changed since the signing; no folder
    shutil.copytree(bundles["a"], tmp_path / "x" / "b")
    with pytest.raises(ValueError, match="the credentials of host 'a', not of host 'b'"):
        check_bundle(dep, "b", tmp_path / "x")
    with pytest.raises(ValueError, match="sign again with 'dacs certs"):
        check_bundle(dep, "a", tmp_path / "c", host_members(dep, plans, "a", drive=True))
    with pytest.raises(ValueError, match="bundle.json: no such file"):
        check_bundle(dep, "a", tmp_path / "nowhere")
    # --keep-ca: the key stays in the folder, not in a bundle, and signs again
    kept = make_bundles(dep, plans, tmp_path / "k", keep_ca=True)
    assert (tmp_path / "k" / "ca.key").is_file() and not list(kept["a"].rglob("ca.key"))
    assert (tmp_path / "k" / "ca.key").stat().st_mode & 0o077 == 0
    again = make_bundles(dep, plans, tmp_path / "k")
    assert (again["b"] / "ca.pem").read_bytes() == (kept["a"] / "ca.pem").read_bytes()
    with pytest.raises(ValueError, match="needs the run's credentials"):
        host_router_config(dep, "a", router_config(7450))


def test_dacs_report_gathers_every_hosts_files(tmp_path):
    from deploy.commands.report import gather

    dep = load_deployment(TWO_HOSTS)
    for host, robot in (("a", "r0"), ("b", "r1")):
        for level in ("locomotion", "gait"):
            (tmp_path / host / "trace").mkdir(parents=True, exist_ok=True)
            (tmp_path / host / "trace" / f"{robot}.{level}.csv").write_text(f"tick,phase\n0,0\n# {host}\n")
        (tmp_path / host / "checkpoints").mkdir()
        (tmp_path / host / "checkpoints" / f"{robot}.locomotion.ckpt").write_bytes(host.encode())
    (tmp_path / "a" / "world_stats.json").write_text("{}\n")
    assert gather(dep, tmp_path / "one", [tmp_path / "a"]) == ["r1.locomotion"]  # b's is missing
    assert gather(dep, tmp_path / "all", [tmp_path / "a", tmp_path / "b"]) == []
    assert sorted(p.name for p in (tmp_path / "all" / "trace").iterdir()) == \
        ["r0.gait.csv", "r0.locomotion.csv", "r1.gait.csv", "r1.locomotion.csv"]
    assert (tmp_path / "all" / "checkpoints" / "r1.locomotion.ckpt").read_bytes() == b"b"
    assert (tmp_path / "all" / "world_stats.json").is_file()
    with pytest.raises(DeploymentError, match="no trace/ folder"):
        gather(dep, tmp_path / "x", [tmp_path / "nowhere"])


def test_dacs_up_checks_the_hosts_listen_endpoints_are_this_machines(tmp_path):
    import socket

    from deploy.run.hosts import check_listen
    from deploy.run.netutil import free_port

    port = free_port()
    hosts = HOSTS.replace("tls/10.0.0.1:7447", f"tls/127.0.0.1:{port}").replace("10.0.0.2", "203.0.113.7")
    dep = load_deployment(write(tmp_path, hosts))
    check_listen(dep, "a")
    with pytest.raises(ValueError, match=r"field 'hosts.b.listen\[0\]': cannot listen on tls/203.0.113.7:7447"):
        check_listen(dep, "b")  # an address of another machine
    with socket.socket() as held:
        held.bind(("127.0.0.1", port))
        held.listen()
        with pytest.raises(ValueError, match="expected an address of this machine and a free port"):
            check_listen(dep, "a")


def test_which_hosts_each_host_watches_and_its_deadline(tmp_path):
    dep = load_deployment(TWO_HOSTS)
    assert dep.lost_after_s == LOST_AFTER_S == 30.0
    # the world's host watches the hosts with levels; another host, the world's host
    assert watched_hosts(dep, "a") == {"b": {"dacs/r1/locomotion/alive", "dacs/r1/gait/alive"}}
    assert watched_hosts(dep, "b") == {"a": {"dacs/_world/world/alive", "dacs/r0/locomotion/alive",
                                             "dacs/r0/gait/alive"}}
    assert load_deployment(write(tmp_path, "[hosts]\nlost_after_s = 2.5\n" + HOSTS)).lost_after_s == 2.5


def test_a_host_is_lost_only_past_the_deadline_after_it_was_seen():
    w = LostHostWatch({"b": {"k1", "k2"}}, lost_after_s=30)
    assert w.update(set(), 0.0) is None and w.update(set(), 100.0) is None  # never seen: still starting
    assert w.update({"k1"}, 101.0) is None
    assert w.update({"k2"}, 102.0) is None  # one token is enough
    assert w.update(set(), 110.0) is None and w.update(set(), 139.9) is None  # gone since 110: a cut
    assert w.update({"k1"}, 140.0) is None  # back in time: the clock starts again
    assert w.update(set(), 150.0) is None
    assert w.update(set(), 180.0) == ("b", 150.0)

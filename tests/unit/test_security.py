"""deploy.security without a bus: who may do what (the ACL), the run's credentials on
disk, their checks, and how tools find them."""
from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass
from fnmatch import fnmatchcase

import pytest
import zenoh

from dacs_bus import keys
from dacs_bus.config import BusConfig
from deploy import security as sec


@dataclass
class Plan:  # the fields of deploy.run.supervisor.ServicePlan the grants read
    name: str
    kind: str
    spec: dict
    alive_key: str


def paper_plans() -> list[Plan]:
    lv = lambda level, below: Plan(f"r0.{level}", "level",  # noqa: E731
                                   {"level": {"robot": "r0", "level": level, "below": below}}, keys.alive("r0", level))
    return [lv("locomotion", None), lv("gait", "locomotion"),
            Plan("world", "world", {"world": {"name": "world", "robots": ["r0"]}}, keys.world_alive("world"))]


def allowed(acl: dict, cn: str, message: str, key: str, flow: str = "ingress") -> bool:
    """Zenoh's decision for a concrete key (the rules here use no wildcard but a
    trailing ``/**``): allowed if a policy of a subject with this CN has a matching
    allow rule, else the default (deny)."""
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"] for s in acl["subjects"] if cn in s["cert_common_names"]}
    for p in acl["policies"]:
        if not subjects & set(p["subjects"]):
            continue
        for rid in p["rules"]:
            r = rules[rid]
            if flow in r["flows"] and message in r["messages"] and any(
                    ke == "**" or ke == key or (ke.endswith("/**") and key.startswith(ke[:-2]))
                    or fnmatchcase(key, ke) for ke in r["key_exprs"]):
                assert r["permission"] == "allow"
                return True
    return acl["default_permission"] == "allow"


def test_each_member_puts_only_its_own_topics():
    acl = sec.acl(sec.grants(paper_plans(), ["r0"]))
    loco, gait, world = (sec.service_cn(n) for n in ("r0.locomotion", "r0.gait", "world"))
    assert allowed(acl, loco, "put", keys.act("r0")) and allowed(acl, loco, "put", keys.report("r0", "locomotion"))
    assert not allowed(acl, loco, "put", keys.sense("r0")) and not allowed(acl, loco, "put", keys.cmd("r0", "gait"))
    assert allowed(acl, gait, "put", keys.cmd("r0", "locomotion"))
    assert not allowed(acl, gait, "put", keys.act("r0"))  # only the bottom level drives the robot
    assert allowed(acl, world, "put", keys.sense("r0")) and allowed(acl, world, "put", keys.world_done("world"))
    assert not allowed(acl, world, "put", keys.act("r0")) and not allowed(acl, world, "put", keys.cmd("r0", "gait"))
    # tokens and queryables: each its own
    assert allowed(acl, loco, "liveliness_token", keys.alive("r0", "locomotion"))
    assert not allowed(acl, loco, "liveliness_token", keys.alive("r0", "gait"))
    assert allowed(acl, loco, "declare_queryable", keys.policy("r0", "locomotion"))
    assert not allowed(acl, gait, "reply", keys.health("r0.locomotion"))
    # the tool reads everything and only reads; samples go to a member only on what it
    # reads, declarations and replies to everyone
    assert allowed(acl, sec.TOOL, "declare_subscriber", keys.sense("r0"))
    assert allowed(acl, sec.TOOL, "query", keys.ALL_HEALTH)
    assert allowed(acl, loco, "put", keys.sense("r0"), flow="egress")
    for cn in (loco, world, sec.TOOL):
        assert allowed(acl, cn, "put", keys.act("r0"), flow="egress") == (cn != loco)
        assert allowed(acl, cn, "declare_subscriber", keys.act("r0"), flow="egress")
        assert allowed(acl, cn, "reply", keys.health("world"), flow="egress")
    for m in ("put", "delete", "liveliness_token", "declare_queryable", "reply"):
        assert not allowed(acl, sec.TOOL, m, keys.act("r0")) and not allowed(acl, sec.TOOL, m, keys.alive("r0", "x"))
    assert not allowed(acl, "someone", "declare_subscriber", keys.sense("r0"))  # not a member: nothing
    assert allowed(acl, sec.ROUTER, "put", keys.act("r0"))  # the router forwards what it admitted
    assert not any(g.cn == sec.DRIVE for g in sec.grants(paper_plans(), ["r0"]))  # only on request


def test_each_member_reads_only_what_it_consumes():
    """Two sharing robots (as deploy/collective_shared.toml) under a collective level."""
    def lv(robot, level, below, above, peer):
        spec = {"robot": robot, "level": level, "below": below, "above": above, "share_every": 50 if peer else 0,
                "share_peers": [peer] if peer else []}
        return Plan(f"{robot}.{level}", "level", {"level": spec}, keys.alive(robot, level))
    plans = [lv("r0", "locomotion", None, "gait", "r1"), lv("r0", "gait", "locomotion", None, None),
             lv("r1", "locomotion", None, "gait", "r0"),
             Plan("world", "world", {"world": {"name": "world", "robots": ["r0", "r1"]}}, keys.world_alive("world")),
             Plan("team", "collective", {"collective": {"name": "team", "robots": ["r0", "r1"], "below": "gait"}},
                  keys.collective("team", "alive"))]
    acl = sec.acl(sec.grants(plans, ["r0", "r1"]))
    loco0, gait0, world, team = (sec.service_cn(n) for n in ("r0.locomotion", "r0.gait", "world", "team"))
    def reads(cn, k):  # it may subscribe and query there, and samples from there are sent to it
        r = [allowed(acl, cn, m, k) for m in sec.READ_MESSAGES] + [allowed(acl, cn, "put", k, flow="egress")]
        assert all(r) or not any(r), (cn, k, r)
        return all(r)
    for k in (keys.sense("r0"), keys.cmd("r0", "locomotion"), keys.share("r1", "locomotion"),
              keys.alive("r1", "locomotion")):
        assert reads(loco0, k), k
    for k in (keys.sense("r1"), keys.cmd("r1", "locomotion"), keys.report("r0", "gait"), keys.act("r0"),
              keys.telemetry("r1", "locomotion"), keys.share("r0", "locomotion"), keys.fault("r0"), "dacs/r1/**"):
        assert not reads(loco0, k), k
    assert reads(gait0, keys.report("r0", "locomotion")) and not reads(gait0, keys.cmd("r0", "gait"))
    assert not reads(gait0, keys.share("r1", "locomotion"))  # it does not share
    for r in ("r0", "r1"):
        assert all(reads(world, k) for k in (keys.act(r), keys.fault(r), keys.reset(r)))
        assert not reads(world, keys.cmd(r, "locomotion")) and not reads(world, keys.sense(r))
        assert reads(team, keys.sense(r)) and not reads(team, keys.act(r))
    assert reads(world, keys.ALL_ALIVE) and reads(team, keys.ALL_ALIVE) and not reads(loco0, keys.ALL_ALIVE)
    assert reads(sec.TOOL, "dacs/r1/**")


def test_drive_and_external_controllers_on_request():
    plans = paper_plans()
    acl = sec.acl(sec.grants(plans, ["r0", "r1"], external={"r1": "locomotion"}, drive=True))
    ext = sec.service_cn("r1.locomotion")
    assert allowed(acl, ext, "put", keys.act("r1")) and not allowed(acl, ext, "put", keys.act("r0"))
    assert allowed(acl, ext, "liveliness_token", keys.alive("r1", "locomotion"))
    for k in (keys.act("r0"), keys.fault("r1"), keys.sense("r0"), keys.cmd("r1", "gait")):
        assert allowed(acl, sec.DRIVE, "put", k)
    assert not allowed(acl, sec.DRIVE, "put", keys.world_done("world"))  # not the world's own keys
    assert not allowed(acl, sec.DRIVE, "reply", keys.health("world"))


def test_an_unknown_service_kind_gets_only_its_token_and_health():
    p = Plan("watcher", "watcher", {}, "dacs/_svc/watcher/alive")
    (g, _tool) = sec.grants([p], [])
    assert g.put == [] and g.tokens == [p.alive_key] and g.queryables == [keys.health("watcher")]


def test_zenoh_accepts_the_acl():
    c = zenoh.Config()
    c.insert_json5("access_control", json.dumps(sec.acl(sec.grants(paper_plans(), ["r0"], drive=True))))
    assert json.loads(c.get_json("access_control"))["default_permission"] == "deny"
    with pytest.raises(ValueError):
        sec.acl([sec.Grant(sec.TOOL), sec.Grant(sec.TOOL)])


def test_credentials_on_disk(tmp_path):
    members = sec.grants(paper_plans(), ["r0"], drive=True)
    creds = sec.make_credentials(tmp_path / "security", members)
    assert stat.S_IMODE((tmp_path / "security").stat().st_mode) == 0o700
    assert sorted(creds.services) == ["r0.gait", "r0.locomotion", "world"]
    assert not list((tmp_path / "security").rglob("ca.key"))  # no certificate can be added
    files = [creds.tool, creds.drive, *creds.services.values()]
    for f in files:
        c = sec.load_credential(f)
        sec.check_credential(c)
        assert stat.S_IMODE(c.key.stat().st_mode) == 0o600 and stat.S_IMODE(f.stat().st_mode) == 0o600
    assert sec.load_credential(creds.services["r0.locomotion"]).name == "service:r0.locomotion"
    assert json.loads(creds.acl_file.read_text()) == sec.acl(members)
    # the folder moves as a whole (paths are relative to the credential file)
    os.rename(tmp_path / "security", tmp_path / "moved")
    sec.check_credential(sec.load_credential(tmp_path / "moved" / "tool.json"))


def test_credential_errors_name_what_failed(tmp_path):
    a = sec.make_credentials(tmp_path / "a", sec.grants([], []))
    b = sec.make_credentials(tmp_path / "b", sec.grants([], []))
    tool_a = sec.load_credential(a.tool)
    foreign = sec.Credential(tool_a.name, tool_a.ca, sec.load_credential(b.tool).cert, tool_a.key, a.tool)
    with pytest.raises(sec.CredentialError, match="not signed by the CA"):
        sec.check_credential(foreign)
    tool_a.key.unlink()
    with pytest.raises(sec.CredentialError, match=r"tool\.key: no such file: the private key of 'tool'"):
        sec.check_credential(tool_a)
    with pytest.raises(sec.CredentialError, match="no such credential file"):
        sec.load_credential(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "tool", "ca": 3}))
    with pytest.raises(sec.CredentialError, match=r"bad\.json: field 'ca': expected a string"):
        sec.load_credential(bad)


def test_secure_bus_and_how_tools_find_a_credential(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.delenv(sec.ENV_CREDENTIALS, raising=False)
    creds = sec.make_credentials(tmp_path / "run" / "security", sec.grants([], [], drive=True))
    bus = sec.secure_bus(BusConfig(connect=["tcp/127.0.0.1:7500"]), sec.load_credential(creds.tool), creds.acl_file)
    assert bus.connect == ["tls/127.0.0.1:7500"] and bus.listen == ["tls/127.0.0.1:0"]
    assert BusConfig.from_dict(bus.to_dict()) == bus  # it travels in a service's spec
    conf = json.loads(bus.to_zenoh().get_json("transport/link/tls"))
    assert conf["enable_mtls"] and conf["connect_certificate"].endswith("tool.pem")
    assert json.loads(bus.to_zenoh().get_json("access_control"))["enabled"]

    assert sec.find_credential("tcp/127.0.0.1:7500") is None  # no run there
    sec.register_run(7500, creds, tmp_path / "run")
    assert sec.find_credential("tcp/127.0.0.1:7500") == creds.tool
    assert sec.find_credential("tls/127.0.0.1:7500", role=sec.DRIVE) == creds.drive
    monkeypatch.setenv(sec.ENV_CREDENTIALS, "/x/env.json")
    assert sec.find_credential("tcp/127.0.0.1:7500") == sec.Path("/x/env.json")
    assert sec.find_credential("tcp/127.0.0.1:7500", "/x/arg.json") == sec.Path("/x/arg.json")
    sec.unregister_run(7500)
    monkeypatch.delenv(sec.ENV_CREDENTIALS)
    assert sec.find_credential("tcp/127.0.0.1:7500") is None


def test_docs_show_the_grants_of_collective_shared():
    """docs/security.md's table for deploy/collective_shared.toml is the code's."""
    from pathlib import Path

    from deploy.run.deployment import load_deployment
    from deploy.run.supervisor import plan_services

    root = Path(__file__).resolve().parents[2]
    dep = load_deployment(root / "deploy" / "collective_shared.toml")
    table = sec.grants_table(sec.grants(plan_services(dep, root / "unused", 7447), [r.name for r in dep.robots]))
    assert table in (root / "docs" / "security.md").read_text()

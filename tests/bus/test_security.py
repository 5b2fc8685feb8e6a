"""A secured run on a real bus: foreign controllers change nothing, a client without
credentials reaches nothing, a tool reads but cannot drive, and a service with a
wrong or missing credential stops with a message naming what failed."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dacs_bus import keys
from dacs_bus.config import BusConfig
from deploy import security

from .conftest import HERE, dacs, wait_for

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "deploy" / "paper.toml"
COLLECTIVE = ROOT / "deploy" / "collective.toml"
TICKS = 150

# An attacker: joins with a credential (or none), answers every sense(t) of ROBOT with
# its own well-formed act(t), floods acts, claims the controller's liveliness token and
# queryables; on SIGTERM writes what it managed to RESULT.
ATTACKER = r"""
import json, signal, sys, threading, time, zenoh
from dacs_bus import keys
from dacs_bus.codec import Act, Sense, decode, encode
from dacs_bus.config import BusConfig, join_error
from deploy import security

endpoint, cred, mode, robot, result = sys.argv[1:6]
out = {"mode": mode, "cred": cred, "connected": False, "errors": [], "senses": 0, "acts": 0, "peers": 0}
def failed(why):
    if why not in out["errors"]:
        out["errors"].append(why)
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
bus = BusConfig(mode=mode, connect=[endpoint])
if cred != "none":
    bus = security.secure_bus(bus, security.load_credential(cred), None)
while not stop.is_set():  # again until the run ends: the router may not be up yet
    try:
        s = zenoh.open(bus.to_zenoh())
    except Exception as e:
        failed(join_error(bus, e))
        time.sleep(0.05)
        continue
    if list(s.info.routers_zid()):
        out["connected"] = True
        break
    failed(join_error(bus, ConnectionError("no router after open")))  # a peer retries in the background
    s.close()
if out["connected"]:
    pub = s.declare_publisher(keys.act(robot), congestion_control=zenoh.CongestionControl.DROP)
    def on_sense(smp):
        try:
            m = decode(smp.payload.to_bytes(), Sense)
        except Exception:
            return
        out["senses"] += 1
        out["last_tick"] = m.tick
        pub.put(encode(Act(tick=m.tick, robot=robot, action=[4, 4, 4, 4])))
        out["acts"] += 1
    sub = s.declare_subscriber(keys.sense(robot), on_sense)
    tok = s.liveliness().declare_token(keys.alive(robot, "locomotion"))
    q = s.declare_queryable(keys.health("world"), lambda query: query.reply(keys.health("world"), b"forged"))
    while not stop.is_set():
        tick = out.get("last_tick", 0)
        for t in (tick, tick + 1):
            pub.put(encode(Act(tick=t, robot=robot, action=[3, 3, 3, 3])))
            out["acts"] += 1
        out["peers"] = max(out["peers"], len(list(s.info.peers_zid())))
        time.sleep(0.002)
    s.close()
with open(result, "w") as f:
    json.dump(out, f)
"""


def start_attacker(endpoint: str, cred: str, mode: str, robot: str, result: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", ATTACKER, endpoint, cred, mode, robot, str(result)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def attacked_run(up_factory, tmp_path, file: Path, robot: str, creds_of: dict[str, str], seed: int, ticks: int):
    """``dacs run`` (the undisturbed trace) and ``dacs up`` with one attacker per entry of
    ``creds_of`` (name -> (credential: "none", "tool" or a service's name; zenoh mode));
    returns (reference folder, bus run, each attacker's result)."""
    ref = tmp_path / "ref"
    r = dacs("run", file, "--ticks", ticks, "--seed", seed, "--out", ref, "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(file, "--ticks", ticks, "--seed", seed, name="attacked")
    sec_dir = up.out / security.SECURITY_DIR
    wait_for(lambda: (sec_dir / "acl.json").exists(), 60, what="the run's credentials")
    attackers = {}
    for name, (cred, mode) in creds_of.items():
        path = {"none": "none", "tool": str(sec_dir / "tool.json")}.get(cred, str(sec_dir / "services" / f"{cred}.json"))
        # the attackers join where services do: tcp/ for the one without credentials, tls/ for the others
        endpoint = up.endpoint if cred == "none" else security.to_tls(up.endpoint)
        attackers[name] = (start_attacker(endpoint, path, mode, robot, tmp_path / f"{name}.json"),
                           tmp_path / f"{name}.json")
    t0 = time.monotonic()
    try:
        assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
        print(f"attacked run: {time.monotonic() - t0:.1f} s")
    finally:
        for proc, _ in attackers.values():
            proc.send_signal(signal.SIGTERM)
        for proc, _ in attackers.values():
            proc.wait(timeout=20)
    results = {name: json.loads(res.read_text()) for name, (_, res) in attackers.items()}
    print(results)
    return ref, up.out, results


def assert_same_run(ref: Path, out: Path) -> None:
    names = sorted(p.name for p in (ref / "trace").iterdir())
    assert names == sorted(p.name for p in (out / "trace").iterdir())
    for n in names:
        assert (ref / "trace" / n).read_bytes() == (out / "trace" / n).read_bytes(), f"trace {n} differs"


def test_foreign_controllers_change_nothing(up_factory, tmp_path):
    ref, out, res = attacked_run(
        up_factory, tmp_path, PAPER, "r0",
        {"nocred": ("none", "client"), "nocred_peer": ("none", "peer"), "tool_peer": ("tool", "peer"),
         "tool_client": ("tool", "client"), "gait_peer": ("r0.gait", "peer")}, seed=3, ticks=TICKS)
    assert_same_run(ref, out)  # 0 foreign messages took effect
    # without credentials: no session at all (the router was there, and refused)
    for name in ("nocred", "nocred_peer"):
        assert not res[name]["connected"], res
        assert any("refused a session without credentials" in e for e in res[name]["errors"]), res[name]
    for name in ("tool_peer", "tool_client", "gait_peer"):
        r = res[name]
        assert r["connected"] and r["senses"] > 0 and r["acts"] > 1000, r  # it read, and it tried hard
    # the peers linked straight to the services' own listeners (the ACL of each session held)
    assert res["tool_peer"]["peers"] >= 1 and res["gait_peer"]["peers"] >= 1, res


@pytest.mark.slow
def test_another_robots_credential_cannot_drive(up_factory, tmp_path):
    ref, out, res = attacked_run(up_factory, tmp_path, COLLECTIVE, "r0",
                                 {"r1_peer": ("r1.locomotion", "peer"), "r1_client": ("r1.locomotion", "client")},
                                 seed=1, ticks=400)
    assert_same_run(ref, out)
    assert all(r["connected"] and r["acts"] > 1000 for r in res.values()), res


def launch(spec: dict, timeout: float = 30.0) -> tuple[int, str, float]:
    t = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "deploy.run.launch", json.dumps(spec)], cwd=ROOT, capture_output=True,
                       text=True, timeout=timeout)
    return r.returncode, r.stdout + r.stderr, time.monotonic() - t


def test_clients_and_services_without_the_runs_credentials(up_factory, tmp_path):
    up = up_factory(HERE / "deployments" / "lockstep.toml", "--ticks", "10000000")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    sec_dir = up.out / security.SECURITY_DIR
    # a tool without credentials: a clear refusal, not a hang
    env = {k: v for k, v in os.environ.items() if k != security.ENV_CREDENTIALS}
    (tmp_path / "runtime").mkdir()
    r = dacs("ps", "--connect", up.endpoint, env={**env, "XDG_RUNTIME_DIR": str(tmp_path / "runtime")})
    assert r.returncode != 0 and "refused a session without credentials" in r.stderr, r.stderr
    # the tool credential (found by port) reads; it cannot drive
    assert {"world", "r0.ctl", "r0.top"} <= set(up.by_name())
    assert json.loads((sec_dir / "tool.json").read_text())["name"] == security.TOOL

    other = security.make_credentials(tmp_path / "other", security.grants([], []))
    level = {"robot": "r0", "level": "top", "plugin": "commander", "params": {"command": 0}, "seed": 0,
             "below": "ctl", "out_dir": str(tmp_path / "intruder")}
    own = security.load_credential(sec_dir / "services" / "r0.top.json")
    for what, cred, expect in (
            ("another run's credential", security.load_credential(other.tool),
             "refused the TLS handshake of 'tool'"),
            ("a missing key", security.Credential(own.name, own.ca, own.cert, tmp_path / "none.key", own.file),
             "none.key: no such file: the private key of 'service:r0.top'")):
        bus = security.secure_bus(BusConfig(connect=[up.endpoint]), cred, None)
        cred_file = tmp_path / f"{what}.json"
        cred.to_file(cred_file)
        spec = {"kind": "level", "name": "r0.top", "bus": bus.to_dict(), "level": level, "log_level": "INFO",
                "credential": str(cred_file)}
        code, log, took = launch(spec)
        assert code != 0 and expect in log, (what, log[-2000:])
        assert took < 15, (what, took)  # it stops: Zenoh's retries end after CONNECT_TIMEOUT_MS
    assert up.by_name()["r0.top"]["state"] == "running"  # and the run goes on


# A listener: joins with a credential, subscribes to and queries every key of r0, and on
# SIGTERM writes how many samples and query replies reached it to RESULT.
LISTENER = r"""
import json, signal, sys, threading, zenoh
from dacs_bus.config import BusConfig
from deploy import security

endpoint, cred, mode, result = sys.argv[1:5]
out = {"samples": 0, "replies": 0, "keys": []}
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
s = zenoh.open(security.secure_bus(BusConfig(mode=mode, connect=[endpoint]), security.load_credential(cred),
                                   None).to_zenoh())
def on_sample(smp):
    out["samples"] += 1
    if str(smp.key_expr) not in out["keys"]:
        out["keys"].append(str(smp.key_expr))
sub = s.declare_subscriber("dacs/r0/**", on_sample)
while not stop.is_set():
    out["replies"] += sum(1 for rep in s.get("dacs/r0/**", timeout=0.5) if rep.ok)
    stop.wait(0.1)
s.close()
with open(result, "w") as f:
    json.dump(out, f)
"""
TWO_SCRIPTED = """
[run]
name = "two-scripted"
checkpoint_every = 0
[[phases]]
name = "only"
ticks = 100000000
[[robots]]
name = "r0"
[[robots.levels]]
name = "locomotion"
plugin = "scripted"
params = { script = [[2, 1, 2, 1], [3, 3, 4, 4], [1, 2, 1, 2], [4, 4, 3, 3]] }
[[robots]]
name = "r1"
levels_from = "r0"
"""


def test_a_member_reads_only_what_it_consumes(up_factory, tmp_path):
    """r1's level credential subscribing to and querying r0's keys gets nothing while the
    run goes on; the tool credential (whose grant reads everything) gets both."""
    f = tmp_path / "two.toml"
    f.write_text(TWO_SCRIPTED)
    up = up_factory(f)
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    sec_dir = up.out / security.SECURITY_DIR
    creds = {"r1_peer": (sec_dir / "services" / "r1.locomotion.json", "peer"),
             "r1_client": (sec_dir / "services" / "r1.locomotion.json", "client"),
             "tool": (sec_dir / "tool.json", "peer")}
    procs = {n: subprocess.Popen([sys.executable, "-c", LISTENER, security.to_tls(up.endpoint), str(c), mode,
                                  str(tmp_path / f"{n}.json")], cwd=ROOT)
             for n, (c, mode) in creds.items()}
    try:
        before = up.by_name()["world"]["ticks"]
        wait_for(lambda: up.by_name()["world"]["ticks"] > before + 200, 60, what="200 ticks more")
    finally:
        for p in procs.values():
            p.send_signal(signal.SIGTERM)
        for p in procs.values():
            p.wait(timeout=20)
    res = {n: json.loads((tmp_path / f"{n}.json").read_text()) for n in procs}
    assert res["tool"]["samples"] > 200 and res["tool"]["replies"] > 0, res  # the listener can see
    for n in ("r1_peer", "r1_client"):
        assert res[n]["samples"] == 0 and res[n]["replies"] == 0, res
    assert up.by_name()["r0.locomotion"]["state"] == "running"
